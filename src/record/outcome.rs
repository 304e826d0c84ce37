//! Did a scripted run do what its script says? From a run folder's `events.jsonl`: a script that
//! takes off must reach `taking_off`, one that switches to consensus must reach `consensus`;
//! otherwise the run failed, and the reason is the last take-off refusal or failsafe recorded.
//! (`flockd sim` exits non-zero with it: a run that did nothing must not look like a success.)

use std::path::Path;

use crate::config::{Config, MissionAction};

/// What the script asked and what the run did not do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Shortfall {
    /// The script takes off, the swarm never did.
    #[error("the script takes off at {at_s:.1} s but the swarm never took off: {why}")]
    NeverTookOff {
        /// The script's take-off time.
        at_s: f64,
        /// The last refusal or failsafe, or what is known.
        why: String,
    },
    /// The script switches to consensus, the swarm never got there.
    #[error("the script switches to consensus at {at_s:.1} s but the swarm never reached it (last state {last}): {why}")]
    NoConsensus {
        /// The script's consensus time.
        at_s: f64,
        /// The last mission state.
        last: String,
        /// The last failsafe, or what is known.
        why: String,
    },
}

/// From `summary.json`'s per-body counters: the UAVs whose body was never accepted, and why.
fn never_tracked(c: &Config, dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let m = v.get("mocap")?;
    let bodies = m
        .get("quality")
        .and_then(|q| q.get("bodies"))
        .or_else(|| m.get("bodies"))?;
    let mut out = Vec::new();
    for r in &c.robots {
        let b = bodies.get(&r.mocap_name)?;
        let n = |k: &str| b.get(k).and_then(serde_json::Value::as_u64).unwrap_or(0);
        if n("accepted") > 0 {
            continue;
        }
        let why = if n("occluded") > 0 {
            "reported occluded in every frame (all six values exactly 0 is Tracker's \"not \
             tracked\"; a body exactly at the origin with zero rotation and no noise reads so: \
             move its start or add scenario noise)"
        } else if n("rejected_volume") > 0 {
            "outside mocap.flight_volume in every frame"
        } else if n("rejected_speed") > 0 {
            "rejected by the speed gate in every frame"
        } else {
            "never in a frame (is its body named as in mocap_name?)"
        };
        out.push(format!("{} ({}): {why}", r.name, r.mocap_name));
    }
    (!out.is_empty()).then(|| format!("not seen by the mocap: {}", out.join("; ")))
}

/// Check the run in `dir` against `c`'s script. `Ok` when the script has neither step, or the
/// run reached them; an unreadable events file is `Ok` (the recorder reported that already).
pub fn check(c: &Config, dir: &Path) -> Result<(), Shortfall> {
    let at = |a: MissionAction| {
        c.mission
            .script
            .iter()
            .find(|s| s.action == a)
            .map(|s| s.at.as_secs_f64())
    };
    let (takeoff, consensus) = (at(MissionAction::Takeoff), at(MissionAction::Consensus));
    if takeoff.is_none() && consensus.is_none() {
        return Ok(());
    }
    let Ok(text) = std::fs::read_to_string(dir.join("events.jsonl")) else {
        return Ok(());
    };
    let mut states = Vec::new();
    let mut last_refusal = None;
    let mut last_failsafe = None;
    // UAVs whose link is down at the end (lost and not restored).
    let mut links_down: Vec<String> = Vec::new();
    for line in text.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        match v.get("kind").and_then(|k| k.as_str()) {
            Some("state") => {
                if let Some(to) = v.get("to").and_then(|t| t.as_str()) {
                    states.push(to.to_owned());
                }
            }
            Some("action")
                if v.get("action").and_then(|a| a.as_str()) == Some("preflight_failed") =>
            {
                last_refusal = v.get("message").and_then(|m| m.as_str()).map(str::to_owned);
            }
            Some(k @ ("link_lost" | "link_restored")) => {
                if let Some(u) = v.get("uav").and_then(|u| u.as_str()) {
                    links_down.retain(|x| x != u);
                    if k == "link_lost" {
                        links_down.push(u.to_owned());
                    }
                }
            }
            Some("failsafe") => {
                last_failsafe = v.get("message").and_then(|m| m.as_str()).map(str::to_owned);
            }
            _ => {}
        }
    }
    let reached = |s: &str| states.iter().any(|x| x == s);
    if let Some(at_s) = takeoff {
        if !reached("taking_off") {
            let links = (!links_down.is_empty()).then(|| {
                format!(
                    "links down at the end: {} (check the radio budget with `flockd check`: too \
                     many Crazyflies or too high rates for their dongles starve the links)",
                    links_down.join(", ")
                )
            });
            let waited = (c.mission.start == crate::config::types::MissionStart::Operator
                && !reached("preflight"))
            .then(|| {
                "the script waits for the operator's take-off (mission.start: operator) and \
                 none came before the run ended (key t, or `flockd ctl takeoff`)"
                    .to_owned()
            });
            let why = last_refusal
                .or_else(|| never_tracked(c, dir))
                .or(links)
                .or(last_failsafe)
                .or(waited)
                .unwrap_or_else(|| {
                    "no take-off was attempted (the links or the mocap never became ready, or \
                     the run ended first)"
                        .to_owned()
                });
            return Err(Shortfall::NeverTookOff { at_s, why });
        }
    }
    if let Some(at_s) = consensus {
        if !reached("consensus") {
            let why = last_failsafe.unwrap_or_else(|| "no failsafe recorded".to_owned());
            let last = states.last().cloned().unwrap_or_else(|| "idle".to_owned());
            return Err(Shortfall::NoConsensus { at_s, last, why });
        }
    }
    Ok(())
}
