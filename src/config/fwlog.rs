//! `firmware_logging`, as in Crazyswarm2's `crazyflies.yaml`: named log blocks ("custom topics")
//! of firmware variables at a rate, set at the top level (Crazyswarm2's `all`), per robot type
//! and per robot. Layers merge per topic name, the more specific replacing (Crazyswarm2's
//! `crazyflie/scripts/crazyflie_server.py` updates one dict with all → type → robot); `enabled`
//! is taken from the most specific layer that sets it (default true when any topic is defined).
//! Limits are the firmware's (`bitcraze/crazyflie-firmware:src/modules/src/log.c`): a period in
//! 10 ms units (1..=255, so 0.4..=100 Hz in steps the firmware can run), at most 9 variables per
//! block as flockd creates it (one create packet) and 15 blocks besides flockd's telemetry block
//! (16 in all). Names are checked against the Crazyflie's log TOC at connect, and the value bytes
//! (≤ 26) once the TOC gives the types (`crate::runtime::services`).

use super::error::{ConfigError, Problem};
pub use super::raw::{RawFwLogging, RawFwTopic};

/// Most variables in one block (one `CreateV2` packet).
pub const MAX_VARS_PER_BLOCK: usize = 9;
/// Most custom blocks per Crazyflie (the firmware's 16 minus flockd's telemetry block).
pub const MAX_BLOCKS: usize = 15;
/// Rate of flockd's own telemetry block (battery, supervisor), Hz.
pub const TELEMETRY_RATE_HZ: f64 = 10.0;

/// One log block a Crazyflie is asked to stream.
#[derive(Debug, Clone, PartialEq)]
pub struct LogBlockSpec {
    /// Topic name (file and channel names; `[A-Za-z0-9_]`).
    pub topic: String,
    /// Samples per second as configured.
    pub rate_hz: f64,
    /// The firmware's period, 10 ms units.
    pub period_10ms: u8,
    /// Variables, `group.name`, in block order.
    pub vars: Vec<String>,
}

fn bad(key: String, why: String) -> ConfigError {
    ConfigError::invalid(key, Problem::FirmwareLogging(why))
}

/// Rates the firmware can run: 100 Hz / k for k = 1..=255.
fn period_10ms(hz: f64) -> Option<u8> {
    if hz.is_nan() || hz <= 0.0 {
        return None;
    }
    let k = 100.0 / hz;
    let r = k.round();
    ((k - r).abs() < 1e-6 && (1.0..=255.0).contains(&r)).then_some(r as u8)
}

fn var_ok(v: &str) -> bool {
    v.split_once('.').is_some_and(|(g, n)| {
        let part = |p: &str| (1..=26).contains(&p.len()) && !p.contains(['\0', '.']);
        part(g) && part(n)
    })
}

/// The blocks of one robot from its layers, least specific first, each with its key prefix
/// (e.g. `firmware_logging`, `robot_types.cf21.firmware_logging`, `robots.cf1.firmware_logging`).
pub fn resolve(
    layers: &[(String, Option<&RawFwLogging>)],
) -> Result<Vec<LogBlockSpec>, ConfigError> {
    let mut enabled = None;
    let mut merged: Vec<(String, String, &RawFwTopic)> = Vec::new();
    for (key, layer) in layers {
        let Some(l) = layer else { continue };
        enabled = l.enabled.or(enabled);
        for (name, t) in l.custom_topics.iter().flat_map(|m| m.0.iter()) {
            let k = format!("{key}.custom_topics.{name}");
            match merged.iter_mut().find(|(n, _, _)| n == name) {
                Some(e) => *e = (name.clone(), k, t),
                None => merged.push((name.clone(), k, t)),
            }
        }
    }
    if enabled == Some(false) {
        return Ok(Vec::new());
    }
    if merged.len() > MAX_BLOCKS {
        let key = merged.last().map_or_else(String::new, |m| m.1.clone());
        return Err(bad(
            key,
            format!(
                "{} topics for one Crazyflie; its firmware holds 16 log blocks and flockd uses one, so at most {MAX_BLOCKS}",
                merged.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(merged.len());
    for (name, key, t) in merged {
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(bad(
                key,
                format!("topic name `{name}`: use letters, digits and `_` only (it names files and channels)"),
            ));
        }
        let hz = t.frequency.0;
        let period = period_10ms(hz).ok_or_else(|| {
            bad(
                format!("{key}.frequency"),
                format!("{hz} Hz is not a rate the firmware can log at: its period is a whole number of 10 ms (1..=255), e.g. 100, 50, 25, 20, 10, 5, 4, 2 or 1 Hz"),
            )
        })?;
        if t.vars.is_empty() || t.vars.len() > MAX_VARS_PER_BLOCK {
            return Err(bad(
                format!("{key}.vars"),
                format!(
                    "has {} variables; a block holds 1..={MAX_VARS_PER_BLOCK} (split it into two topics)",
                    t.vars.len()
                ),
            ));
        }
        for (k, v) in t.vars.iter().enumerate() {
            if !var_ok(v) {
                return Err(bad(
                    format!("{key}.vars[{k}]"),
                    format!("`{v}` is not a log variable name of the form group.name (each part 1..=26 bytes)"),
                ));
            }
            if t.vars.iter().take(k).any(|w| w == v) {
                return Err(bad(
                    format!("{key}.vars[{k}]"),
                    format!("`{v}` is listed twice"),
                ));
            }
        }
        out.push(LogBlockSpec {
            topic: name,
            rate_hz: hz,
            period_10ms: period,
            vars: t.vars.clone(),
        });
    }
    Ok(out)
}

/// Log packets per second a Crazyflie sends with these blocks (flockd's telemetry included).
pub fn downlink_rate_hz(blocks: &[LogBlockSpec]) -> f64 {
    TELEMETRY_RATE_HZ
        + blocks
            .iter()
            .map(|b| 100.0 / f64::from(b.period_10ms))
            .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(yaml: &str) -> RawFwLogging {
        serde_yaml::from_str(yaml).expect("yaml")
    }

    #[test]
    fn rates_are_whole_10_ms_periods() {
        assert_eq!(period_10ms(50.0), Some(2));
        assert_eq!(period_10ms(100.0), Some(1));
        assert_eq!(period_10ms(0.5), Some(200));
        assert_eq!(period_10ms(30.0), None);
        assert_eq!(period_10ms(200.0), None);
        assert_eq!(period_10ms(0.1), None);
        assert_eq!(period_10ms(-1.0), None);
    }

    #[test]
    fn layers_merge_per_topic_and_the_most_specific_wins() {
        let all = layer("custom_topics: { a: { frequency: 10, vars: [pm.vbat] }, b: { frequency: 1, vars: [x.y] } }");
        let robot =
            layer("custom_topics: { a: { frequency: 50, vars: [stateEstimate.z, pm.vbat] } }");
        let got = resolve(&[
            ("firmware_logging".into(), Some(&all)),
            ("robots.cf1.firmware_logging".into(), Some(&robot)),
        ])
        .expect("valid");
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].topic, "a");
        assert_eq!(got[0].period_10ms, 2);
        assert_eq!(got[0].vars, ["stateEstimate.z", "pm.vbat"]);
        assert_eq!(got[1].topic, "b");
        assert!((downlink_rate_hz(&got) - 61.0).abs() < 1e-9);
        let off = layer("enabled: false");
        let none = resolve(&[
            ("firmware_logging".into(), Some(&all)),
            ("robots.cf1.firmware_logging".into(), Some(&off)),
        ])
        .expect("valid");
        assert!(none.is_empty());
    }

    #[test]
    fn bad_topics_are_named_with_their_key() {
        let cases = [
            (
                "custom_topics: { a: { frequency: 30, vars: [pm.vbat] } }",
                "firmware_logging.custom_topics.a.frequency: 30 Hz is not a rate",
            ),
            (
                "custom_topics: { a: { frequency: 10, vars: [] } }",
                "firmware_logging.custom_topics.a.vars: has 0 variables",
            ),
            (
                "custom_topics: { a: { frequency: 10, vars: [vbat] } }",
                "firmware_logging.custom_topics.a.vars[0]: `vbat` is not a log variable",
            ),
            (
                "custom_topics: { a: { frequency: 10, vars: [pm.vbat, pm.vbat] } }",
                "vars[1]: `pm.vbat` is listed twice",
            ),
            (
                "custom_topics: { a-b: { frequency: 10, vars: [pm.vbat] } }",
                "topic name `a-b`",
            ),
        ];
        for (yaml, want) in cases {
            let l = layer(yaml);
            let e = resolve(&[("firmware_logging".into(), Some(&l))])
                .expect_err(yaml)
                .to_string();
            assert!(e.contains(want), "{yaml}: {e}");
        }
        let unknown = serde_yaml::from_str::<RawFwLogging>("custom_topic: {}");
        assert!(unknown.is_err());
    }
}
