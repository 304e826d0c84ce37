//! Validation of the time-line sections: `mission` (take-off, hold, consensus, land script),
//! `scenario` (simulator seed, noise, disturbances) and the flight-volume check of initial
//! positions and formation slots. Field helpers come from `fields`, defaults from `defaults`.

use std::time::Duration;

use nalgebra::Vector3;

use super::defaults::{DEFAULT_HOVER_HOLD_S, DEFAULT_LAND_DURATION_S, DEFAULT_TAKEOFF_DURATION_S};
use super::error::{ConfigError, Problem};
use super::fields::{finite_range, index_of, order, seconds, vec3};
use super::graph::Graph;
use super::raw::{self, FaultKind, Finite};
use super::types::*;

pub(crate) fn mission_section(
    m: Option<raw::RawMission>,
    graph: &Graph,
) -> Result<MissionConfig, ConfigError> {
    let m = m.unwrap_or(raw::RawMission {
        start: None,
        takeoff_height_m: None,
        takeoff_duration_s: None,
        hover_hold_s: None,
        land_duration_s: None,
        script: None,
    });
    let leader_z = graph.leader_m().z;
    let height = match m.takeoff_height_m {
        Some(h) => finite_range("mission.takeoff_height_m", h, 0.1, 3.0)?,
        None => finite_range("graph.leader_m[2]", Finite(leader_z), 0.1, 3.0)?,
    };
    let takeoff = seconds(
        "mission.takeoff_duration_s",
        m.takeoff_duration_s,
        DEFAULT_TAKEOFF_DURATION_S,
        60.0,
    )?;
    if takeoff < Duration::from_millis(500) {
        return Err(order(
            "mission.takeoff_duration_s",
            format!("{} s is too short (at least 0.5 s)", takeoff.as_secs_f64()),
        ));
    }
    if m.hover_hold_s.is_some() && m.script.is_some() {
        return Err(ConfigError::invalid(
            "mission.hover_hold_s",
            Problem::NotAllowed {
                context:
                    "with mission.script (it only times the default script's switch to consensus)",
            },
        ));
    }
    let hover_hold = seconds(
        "mission.hover_hold_s",
        m.hover_hold_s,
        DEFAULT_HOVER_HOLD_S,
        600.0,
    )?;
    let land = seconds(
        "mission.land_duration_s",
        m.land_duration_s,
        DEFAULT_LAND_DURATION_S,
        60.0,
    )?;
    if land < Duration::from_millis(500) {
        return Err(order(
            "mission.land_duration_s",
            format!("{} s is too short (at least 0.5 s)", land.as_secs_f64()),
        ));
    }
    let script = match m.script {
        None => vec![
            MissionStep {
                at: Duration::ZERO,
                action: MissionAction::Takeoff,
            },
            MissionStep {
                at: takeoff + hover_hold,
                action: MissionAction::Consensus,
            },
        ],
        Some(steps) => {
            let mut out: Vec<MissionStep> = Vec::with_capacity(steps.len());
            let mut airborne_at: Option<Duration> = None;
            for (k, s) in steps.iter().enumerate() {
                let key = format!("mission.script[{k}]");
                let at = seconds(&format!("{key}.at_s"), Some(s.at_s), 0.0, 86_400.0)?;
                if let Some(prev) = out.last() {
                    if at <= prev.at {
                        return Err(order(
                            &format!("{key}.at_s"),
                            format!(
                                "{} s is not after the previous step at {} s",
                                at.as_secs_f64(),
                                prev.at.as_secs_f64()
                            ),
                        ));
                    }
                }
                match (s.action, airborne_at) {
                    (MissionAction::Takeoff, _) => airborne_at = Some(at + takeoff),
                    (_, None) => {
                        return Err(order(
                            &format!("{key}.do"),
                            "the first step must be takeoff".to_owned(),
                        ));
                    }
                    (MissionAction::Land, Some(_)) => airborne_at = None,
                    (MissionAction::Hold | MissionAction::Consensus, Some(up)) if at < up => {
                        return Err(order(
                            &format!("{key}.at_s"),
                            format!(
                                "{} s is before the take-off ramp ends at {} s",
                                at.as_secs_f64(),
                                up.as_secs_f64()
                            ),
                        ));
                    }
                    (MissionAction::Hold | MissionAction::Consensus, Some(_)) => {}
                }
                out.push(MissionStep {
                    at,
                    action: s.action,
                });
            }
            if out.is_empty() {
                return Err(ConfigError::invalid("mission.script", Problem::Missing));
            }
            out
        }
    };
    Ok(MissionConfig {
        start: m.start.unwrap_or_default(),
        takeoff_height_m: height,
        takeoff_duration: takeoff,
        hover_hold,
        land_duration: land,
        script,
    })
}

pub(crate) fn check_volume(
    v: &FlightVolume,
    robots: &[Robot],
    graph: &Graph,
    mission: &MissionConfig,
) -> Result<(), ConfigError> {
    let outside = |key: String, what: &'static str, p: Vector3<f64>| {
        ConfigError::invalid(
            key,
            Problem::OutsideVolume {
                what,
                x: p.x,
                y: p.y,
                z: p.z,
            },
        )
    };
    for r in robots {
        // The slot first: an omitted start is under it.
        let mut slot = graph.leader_m() + r.offset_m;
        slot.z = mission.takeoff_height_m + r.offset_m.z;
        if !v.contains(&slot) {
            return Err(outside(
                format!("robots.{}.offset_m", r.name),
                "formation slot x_0 + offset",
                slot,
            ));
        }
        if !v.contains(&r.initial_position_m) {
            return Err(outside(
                format!("robots.{}.initial_position_m", r.name),
                "initial position",
                r.initial_position_m,
            ));
        }
    }
    Ok(())
}

/// The values `scenario.firmware` accepts.
pub const SIM_FIRMWARE_VALUES: &str =
    "\"2023.02\", \"2023.06\", \"2025.12\", \"2026.04\" or \"2026.04-brushless\"";

fn firmware_profile(t: &str) -> Option<cfsim::profile::FirmwareProfile> {
    use cfsim::profile::FirmwareProfile as F;
    Some(match t {
        "2023.02" => F::V2023_02,
        "2023.06" => F::V2023_06,
        "2025.12" => F::V2025,
        "2026.04" => F::V2026_04,
        "2026.04-brushless" => F::Brushless2026,
        _ => return None,
    })
}

pub(crate) fn scenario_section(
    s: raw::RawScenario,
    names: &[&str],
) -> Result<ScenarioConfig, ConfigError> {
    let duration = match s.duration_s {
        Some(d) => Some(seconds("scenario.duration_s", Some(d), 0.0, 86_400.0)?),
        None => None,
    };
    let firmware = match s.firmware.as_deref() {
        None => cfsim::profile::FirmwareProfile::default(),
        Some(t) => firmware_profile(t.trim()).ok_or_else(|| {
            ConfigError::invalid(
                "scenario.firmware",
                Problem::UnknownFirmware {
                    value: t.to_owned(),
                    kind: "emulated Crazyflie",
                    accepted: SIM_FIRMWARE_VALUES,
                },
            )
        })?,
    };
    if s.noise.as_ref().is_some_and(|n| n.sigma_vel_mps.is_some()) {
        return Err(ConfigError::invalid(
            "scenario.noise.sigma_vel_mps",
            Problem::Unsupported {
                why: "the simulated Vicon measures positions only and the daemon estimates velocity from them, so velocity noise follows from sigma_pos_m (controller.noise.sigma_vel_mps sets the bound (58) in flockd check); remove the key",
            },
        ));
    }
    let noise = match s.noise {
        Some(n) => Some(ScenarioNoise {
            sigma_pos_m: n
                .sigma_pos_m
                .map(|v| finite_range("scenario.noise.sigma_pos_m", v, 0.0, 1.0))
                .transpose()?,
            bounded_m: opt_range("scenario.noise.bounded_m", n.bounded_m, 0.0, 1.0)?,
            outlier_prob: opt_range("scenario.noise.outlier_prob", n.outlier_prob, 0.0, 1.0)?,
            outlier_m: opt_range("scenario.noise.outlier_m", n.outlier_m, 0.0, 10.0)?,
            dropout_prob: opt_range("scenario.noise.dropout_prob", n.dropout_prob, 0.0, 1.0)?,
            frame_drop_prob: opt_range(
                "scenario.noise.frame_drop_prob",
                n.frame_drop_prob,
                0.0,
                1.0,
            )?,
            delay_prob: opt_range("scenario.noise.delay_prob", n.delay_prob, 0.0, 1.0)?,
            delay_frames: match n.delay_frames {
                None => 1,
                Some(f) if (1..=100).contains(&f) => f,
                Some(f) => {
                    return Err(ConfigError::invalid(
                        "scenario.noise.delay_frames",
                        Problem::IntOutOfRange {
                            value: u64::from(f),
                            min: 1,
                            max: 100,
                        },
                    ))
                }
            },
        }),
        None => None,
    };
    let mut disturbances = Vec::new();
    for (k, d) in s.disturbances.unwrap_or_default().into_iter().enumerate() {
        let key = format!("scenario.disturbances[{k}]");
        let at = seconds(&format!("{key}.at_s"), Some(d.at_s), 0.0, 86_400.0)?;
        if let Some(total) = duration {
            if at >= total {
                return Err(order(
                    &format!("{key}.at_s"),
                    format!(
                        "{} s is not before scenario.duration_s {} s",
                        at.as_secs_f64(),
                        total.as_secs_f64()
                    ),
                ));
            }
        }
        let uav = index_of(&format!("{key}.uav"), names, &d.uav)?;
        let dur_key = format!("{key}.duration_s");
        let dur = d
            .duration_s
            .ok_or_else(|| ConfigError::invalid(&dur_key, Problem::Missing))?;
        let duration = seconds(&dur_key, Some(dur), 0.0, 600.0)?;
        if duration.is_zero() {
            return Err(ConfigError::invalid(
                dur_key,
                Problem::NotPositive { value: 0.0 },
            ));
        }
        let effect = match d.kind {
            DisturbanceKind::Push => {
                if d.force_n.is_some() {
                    return Err(ConfigError::invalid(
                        format!("{key}.force_n"),
                        Problem::NotAllowed {
                            context: "for kind push (use offset_m)",
                        },
                    ));
                }
                let off = d.offset_m.ok_or_else(|| {
                    ConfigError::invalid(format!("{key}.offset_m"), Problem::Missing)
                })?;
                DisturbanceEffect::Push {
                    offset_m: vec3(off),
                }
            }
            DisturbanceKind::Pulse => {
                if d.offset_m.is_some() {
                    return Err(ConfigError::invalid(
                        format!("{key}.offset_m"),
                        Problem::NotAllowed {
                            context: "for kind pulse (use force_n)",
                        },
                    ));
                }
                let f = d.force_n.ok_or_else(|| {
                    ConfigError::invalid(format!("{key}.force_n"), Problem::Missing)
                })?;
                DisturbanceEffect::Pulse { force_n: vec3(f) }
            }
        };
        disturbances.push(Disturbance {
            at,
            uav,
            effect,
            duration,
        });
    }
    let mut faults = Vec::new();
    for (k, f) in s.faults.unwrap_or_default().into_iter().enumerate() {
        let key = format!("scenario.faults[{k}]");
        let at = seconds(&format!("{key}.at_s"), Some(f.at_s), 0.0, 86_400.0)?;
        let uav = f
            .uav
            .as_deref()
            .map(|u| index_of(&format!("{key}.uav"), names, u))
            .transpose()?;
        let needs_uav = !matches!(f.kind, FaultKind::MocapStop);
        if needs_uav && uav.is_none() {
            return Err(ConfigError::invalid(format!("{key}.uav"), Problem::Missing));
        }
        let kind_context = match f.kind {
            FaultKind::LinkOutage => "for kind link-outage",
            FaultKind::LinkLoss => "for kind link-loss",
            FaultKind::MocapBias => "for kind mocap-bias",
            FaultKind::Stubborn => "for kind stubborn",
            FaultKind::MocapStop => "for kind mocap-stop (it stops every body)",
            FaultKind::DongleUnplug => "for kind dongle-unplug",
        };
        let ignored = [
            ("uav", !needs_uav && f.uav.is_some()),
            ("loss", f.kind != FaultKind::LinkLoss && f.loss.is_some()),
            (
                "offset_m",
                !matches!(f.kind, FaultKind::MocapBias | FaultKind::Stubborn)
                    && f.offset_m.is_some(),
            ),
        ];
        if let Some((field, _)) = ignored.iter().find(|(_, bad)| *bad) {
            return Err(ConfigError::invalid(
                format!("{key}.{field}"),
                Problem::NotAllowed {
                    context: kind_context,
                },
            ));
        }
        let duration = f
            .duration_s
            .map(|d| seconds(&format!("{key}.duration_s"), Some(d), 0.0, 86_400.0))
            .transpose()?;
        let offset = |f: &raw::RawFault| {
            f.offset_m
                .map(vec3)
                .ok_or_else(|| ConfigError::invalid(format!("{key}.offset_m"), Problem::Missing))
        };
        let effect = match f.kind {
            FaultKind::LinkOutage => FaultEffect::LinkOutage,
            FaultKind::LinkLoss => FaultEffect::LinkLoss {
                loss: f
                    .loss
                    .map(|v| finite_range(&format!("{key}.loss"), v, 0.0, 1.0))
                    .transpose()?
                    .ok_or_else(|| ConfigError::invalid(format!("{key}.loss"), Problem::Missing))?,
            },
            FaultKind::MocapBias => FaultEffect::MocapBias {
                offset_m: offset(&f)?,
            },
            FaultKind::Stubborn => FaultEffect::Stubborn {
                offset_m: offset(&f)?,
            },
            FaultKind::MocapStop => FaultEffect::MocapStop,
            FaultKind::DongleUnplug => FaultEffect::DongleUnplug,
        };
        faults.push(Fault {
            at,
            uav,
            effect,
            duration,
        });
    }
    let mocap_rate_hz = match s.mocap_rate_hz {
        None => 100,
        Some(r) if (1..=1000).contains(&r) => r,
        Some(r) => {
            return Err(ConfigError::invalid(
                "scenario.mocap_rate_hz",
                Problem::IntOutOfRange {
                    value: u64::from(r),
                    min: 1,
                    max: 1000,
                },
            ))
        }
    };
    Ok(ScenarioConfig {
        seed: s.seed,
        firmware,
        mocap_rate_hz,
        faults,
        duration,
        noise,
        disturbances,
    })
}

fn opt_range(key: &str, v: Option<raw::Finite>, min: f64, max: f64) -> Result<f64, ConfigError> {
    v.map_or(Ok(0.0), |v| finite_range(key, v, min, max))
}
