//! `flockd check --plan`: the fewest dongles of one kind that carry a config's swarm within the
//! radio budget (`radio::link::budget`, 90 % busy at most: the rest is headroom for retries), a
//! channel per dongle and an address per Crazyflie as Crazyswarm does it (radio://K/<channel>/2M/
//! E7E7E7E7XX), written as a config fragment and, on request, as the whole config with the plan
//! applied (then loaded again, so what is written validates). A robot keeps its address when its
//! last byte (the packed-pose id) is unique in the swarm.

use radio::link::budget::{self, BudgetInput, DongleProtocol, PoseMode};
use radio::uri::Uri;

use crate::config::analysis::MAX_DONGLE_UTILISATION;
use crate::config::{Config, PoseStreaming};

/// Channels handed to dongles in order: 5 MHz apart (a 2M link takes 2 MHz), inside the
/// Crazyradio 2.0's 0..=100.
pub const CHANNELS: [u8; 21] = [
    80, 90, 100, 70, 60, 50, 40, 30, 20, 10, 0, 85, 95, 75, 65, 55, 45, 35, 25, 15, 5,
];

/// Why no plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Too many for one channel each.
    #[error("{uavs} UAVs need more than {max} {kind} dongles (one channel each): lower radio.setpoint_rate_hz or radio.pose_rate_hz, or use a faster dongle kind")]
    TooMany {
        /// UAVs.
        uavs: usize,
        /// Most dongles planned.
        max: usize,
        /// The kind.
        kind: DongleProtocol,
    },
    /// More Crazyflies than packed-pose ids.
    #[error("{0} UAVs: packed poses address Crazyflies by the last address byte, 1..=254")]
    Ids(usize),
    /// A robot that is not on a Crazyradio.
    #[error("{0} is not on a radio:// link; the plan covers Crazyradio swarms: give every robot a radio:// URI (any channel and address: the plan replaces them), or disable it (enabled: false) for the plan")]
    NotRadio(String),
}

/// One planned dongle.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedDongle {
    /// Its index (plug order).
    pub index: u32,
    /// Its channel.
    pub channel: u8,
    /// The robots on it (config order).
    pub robots: Vec<String>,
    /// Busy fraction it will run at.
    pub utilisation: f64,
}

/// A plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The dongle kind.
    pub kind: DongleProtocol,
    /// The dongles.
    pub dongles: Vec<PlannedDongle>,
    /// Each robot's new URI, config order.
    pub uris: Vec<(String, String)>,
}

/// `kind` as a `radio.dongles[]` entry's fields.
fn dongle_fields(kind: DongleProtocol) -> &'static str {
    match kind {
        DongleProtocol::Cr2Inline => "kind: crazyradio2, inline_mode: true",
        DongleProtocol::Cr2Legacy => "kind: crazyradio2",
        DongleProtocol::PaMaster => "kind: crazyradio-pa, firmware: \"99.55\"",
        DongleProtocol::PaRelease => "kind: crazyradio-pa, firmware: \"0.53\"",
    }
}

/// The plan for `c`'s robots on dongles of `kind`.
pub fn plan(c: &Config, kind: DongleProtocol) -> Result<Plan, PlanError> {
    let n = c.robots.len();
    if n > 254 {
        return Err(PlanError::Ids(n));
    }
    let input = |ds: &[DongleProtocol], uavs: usize| {
        let pose_mode = match c.radio.pose_streaming {
            PoseStreaming::PackedBroadcast => PoseMode::PackedPose,
            PoseStreaming::Unicast => PoseMode::Unicast,
        };
        budget::evaluate(&BudgetInput {
            dongles: ds,
            uavs,
            setpoint_rate_hz: f64::from(c.radio.setpoint_rate_hz.get()),
            pose_rate_hz: f64::from(c.radio.pose_rate_hz.get()),
            pose_mode,
            broadcast_repeats: c.radio.broadcast_repeats,
            poll_rate_hz: 0.0,
            max_utilisation: MAX_DONGLE_UTILISATION,
            rate_base_hz: Some(c.controller.rate_hz.get()),
        })
    };
    // The fewest dongles whose busiest one (ceil(n / k) UAVs) fits.
    let k = (1..=CHANNELS.len())
        .find(|&k| input(&[kind], n.div_ceil(k)).fits())
        .ok_or(PlanError::TooMany {
            uavs: n,
            max: CHANNELS.len(),
            kind,
        })?;
    // Keep an address whose last byte is unique in the swarm; else E7E7E7E7XX by position.
    let mut last_bytes: Vec<Option<u8>> = Vec::with_capacity(n);
    for r in &c.robots {
        match &r.uri {
            Uri::Radio(u) => last_bytes.push(Some(u.address.cf_id())),
            _ => return Err(PlanError::NotRadio(r.name.clone())),
        }
    }
    let unique = |b: u8| last_bytes.iter().filter(|x| **x == Some(b)).count() == 1;
    let mut used: Vec<u8> = last_bytes
        .iter()
        .flatten()
        .copied()
        .filter(|b| unique(*b) && *b != 0 && *b != 0xFF)
        .collect();
    let mut next_free = 1u8;
    let mut dongles: Vec<PlannedDongle> = (0..k)
        .map(|d| PlannedDongle {
            index: u32::try_from(d).unwrap_or(u32::MAX),
            channel: CHANNELS.get(d).copied().unwrap_or(80),
            robots: Vec::new(),
            utilisation: 0.0,
        })
        .collect();
    let mut uris = Vec::with_capacity(n);
    for (i, r) in c.robots.iter().enumerate() {
        let keep = last_bytes
            .get(i)
            .copied()
            .flatten()
            .filter(|b| unique(*b) && *b != 0 && *b != 0xFF);
        let id = match keep {
            Some(b) => b,
            None => {
                while used.contains(&next_free) {
                    next_free = next_free.saturating_add(1);
                }
                used.push(next_free);
                next_free
            }
        };
        // Contiguous blocks: robots next to each other in the config share a dongle.
        let d = i * k / n.max(1);
        let Some(dongle) = dongles.get_mut(d) else {
            continue;
        };
        dongle.robots.push(r.name.clone());
        uris.push((
            r.name.clone(),
            format!(
                "radio://{}/{}/2M/E7E7E7E7{id:02X}",
                dongle.index, dongle.channel
            ),
        ));
    }
    for d in &mut dongles {
        d.utilisation = input(&[kind], d.robots.len()).worst();
    }
    Ok(Plan {
        kind,
        dongles,
        uris,
    })
}

impl Plan {
    /// What it proposes, in words.
    pub fn summary(&self, c: &Config) -> String {
        let busiest = self
            .dongles
            .iter()
            .map(|d| d.utilisation)
            .fold(0.0, f64::max);
        let per: Vec<usize> = self.dongles.iter().map(|d| d.robots.len()).collect();
        format!(
            "radio plan: {} UAVs at {} Hz setpoints, poses {} at {} Hz: {} × {} ({} UAVs each), busiest dongle {:.0}% (limit {:.0}%)",
            self.uris.len(),
            c.radio.setpoint_rate_hz.get(),
            crate::config::raw::word(&c.radio.pose_streaming),
            c.radio.pose_rate_hz.get(),
            self.dongles.len(),
            self.kind,
            per.iter().map(usize::to_string).collect::<Vec<_>>().join("/"),
            busiest * 100.0,
            MAX_DONGLE_UTILISATION * 100.0
        )
    }

    /// The config fragment (YAML): `radio.dongles` and each robot's `uri`.
    pub fn fragment(&self) -> String {
        let mut s = String::from(
            "# Set each Crazyflie to its channel and address (cfclient: Connect > Configure 2.x);\n\
             # plug the dongles in this order, or name them by serial in the URIs.\nradio:\n  dongles:\n",
        );
        for d in &self.dongles {
            s.push_str(&format!(
                "    - {{ dongle: {}, {} }}   # channel {}: {}\n",
                d.index,
                dongle_fields(self.kind),
                d.channel,
                d.robots.join(", ")
            ));
        }
        s.push_str("robots:\n");
        for (name, uri) in &self.uris {
            s.push_str(&format!("  {name}: {{ uri: {uri} }}\n"));
        }
        s
    }

    /// `text` (the config as written) with the plan applied: `radio.dongles` replaced, each
    /// robot's `uri` set (an overlay entry is added for a robot from `robots_from`). Comments are
    /// not kept.
    pub fn apply(&self, text: &str) -> Result<String, serde_yaml::Error> {
        use serde_yaml::{Mapping, Value};
        let mut doc: Value = serde_yaml::from_str(text)?;
        let fragment: Value = serde_yaml::from_str(&self.fragment())?;
        let Value::Mapping(root) = &mut doc else {
            return serde_yaml::to_string(&doc);
        };
        let dongles = fragment
            .get("radio")
            .and_then(|r| r.get("dongles"))
            .cloned()
            .unwrap_or(Value::Null);
        let radio = root
            .entry(Value::from("radio"))
            .or_insert_with(|| Value::Mapping(Mapping::new()));
        if let Value::Mapping(r) = radio {
            r.insert(Value::from("dongles"), dongles);
        }
        let robots = root
            .entry(Value::from("robots"))
            .or_insert_with(|| Value::Mapping(Mapping::new()));
        if let Value::Mapping(rs) = robots {
            for (name, uri) in &self.uris {
                let entry = rs
                    .entry(Value::from(name.as_str()))
                    .or_insert_with(|| Value::Mapping(Mapping::new()));
                if let Value::Mapping(e) = entry {
                    e.insert(Value::from("uri"), Value::from(uri.as_str()));
                }
            }
        }
        let body = serde_yaml::to_string(&doc)?;
        Ok(format!(
            "# Written by `flockd check --plan` ({} × {}); the config's comments are not kept.\n{body}",
            self.dongles.len(),
            self.kind
        ))
    }
}
