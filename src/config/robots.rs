//! Assembling the robot list: from the flockd `robots:` map, or from a Crazyswarm2
//! `crazyflies.yaml` (`robots_from:`) with flockd `robots:` entries as overlays; then the per-robot
//! checks (URI, dongle limits, unique names/addresses/packed ids/mocap names, slot spacing).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Vector3;
use radio::uri::{DataRate, Uri};

use super::crazyswarm::{self, ImportedRobot};
use super::error::{ConfigError, Problem};
use super::fields::{finite_range, firmware_params, vec3};
use super::raw::{Finite, OrderedMap, PoseStreaming, RawFwLogging, RawRobot, RawRobotType};
use super::types::{RadioConfig, Robot, RobotType};

/// Mass of a Crazyflie 2.1 with a marker deck when no robot type says otherwise, kg.
pub const DEFAULT_MASS_KG: f64 = 0.032;
/// Minimum horizontal distance between two formation slots, m.
pub const MIN_SLOT_SEPARATION_M: f64 = 0.2;

/// Robots before per-field validation, with the key prefix their errors use.
struct Candidate {
    name: String,
    key: String,
    raw: RawRobot,
    mocap_enabled: bool,
    battery_critical_v: Option<f64>,
    /// From a crazyflies.yaml: its types need not exist in flockd's `robot_types`.
    imported: bool,
    /// Its crazyflies.yaml `firmware_logging` layers (all, type, robot), key paths in that file.
    imported_logging: Vec<(String, RawFwLogging)>,
}

/// The enabled robots in order, and the names of the disabled ones.
/// What a robot takes when its entry does not say.
#[derive(Debug, Clone)]
pub(crate) struct RobotDefaults {
    /// `controller.hover_thrust_pwm`.
    pub hover_pwm: u16,
    /// `failsafe.battery_low_v`.
    pub battery_v: f64,
    /// `graph.leader_m`: an omitted start is on the floor under leader + offset.
    pub leader_m: Vector3<f64>,
    /// The top-level `firmware_logging` (every robot's least specific layer).
    pub firmware_logging: Option<RawFwLogging>,
}

pub(crate) fn build(
    robots_from: Option<&str>,
    robots: Option<OrderedMap<RawRobot>>,
    robot_types: &OrderedMap<RawRobotType>,
    base_dir: &Path,
    radio: &RadioConfig,
    defaults: &RobotDefaults,
) -> Result<(Vec<Robot>, Vec<String>), ConfigError> {
    let candidates = match robots_from {
        Some(file) => imported(file, robots.unwrap_or_default(), base_dir)?,
        None => {
            let robots = robots.ok_or_else(|| ConfigError::invalid("robots", Problem::Missing))?;
            robots
                .0
                .into_iter()
                .map(|(name, raw)| Candidate {
                    key: format!("robots.{name}"),
                    name,
                    raw,
                    mocap_enabled: true,
                    battery_critical_v: None,
                    imported: false,
                    imported_logging: Vec::new(),
                })
                .collect()
        }
    };

    let mut enabled = Vec::new();
    let mut disabled = Vec::new();
    for c in candidates {
        if !c.raw.enabled.unwrap_or(true) {
            disabled.push(c.name);
            continue;
        }
        if !c.mocap_enabled {
            return Err(ConfigError::invalid(
                "robots_from",
                Problem::NoMotionCapture {
                    robot: c.name,
                    file: robots_from.unwrap_or_default().to_owned(),
                },
            ));
        }
        enabled.push(robot(c, robot_types, radio, defaults)?);
    }
    if enabled.is_empty() {
        return Err(ConfigError::invalid("robots", Problem::NoRobots));
    }
    check_unique(&enabled, radio)?;
    Ok((enabled, disabled))
}

/// Imported `firmware_params` with a flockd overlay's entries replacing same-named ones.
fn overlay_params(
    base: Option<OrderedMap<Finite>>,
    over: Option<&OrderedMap<Finite>>,
) -> Option<OrderedMap<Finite>> {
    let Some(over) = over else {
        return base;
    };
    let mut out = base.unwrap_or_default();
    for (k, v) in &over.0 {
        match out.0.iter_mut().find(|(n, _)| n == k) {
            Some(e) => e.1 = *v,
            None => out.0.push((k.clone(), *v)),
        }
    }
    Some(out)
}

fn imported(
    file: &str,
    overlays: OrderedMap<RawRobot>,
    base_dir: &Path,
) -> Result<Vec<Candidate>, ConfigError> {
    let path = base_dir.join(file);
    let text = std::fs::read_to_string(&path).map_err(|source| {
        ConfigError::invalid(
            "robots_from",
            Problem::RobotsFromIo {
                file: file.to_owned(),
                source,
            },
        )
    })?;
    let list: Vec<ImportedRobot> = crazyswarm::parse(&text).map_err(|source| {
        ConfigError::invalid(
            "robots_from",
            Problem::RobotsFrom {
                file: file.to_owned(),
                source,
            },
        )
    })?;
    for (name, _) in &overlays.0 {
        if !list.iter().any(|r| r.name == *name) {
            return Err(ConfigError::invalid(
                format!("robots.{name}"),
                Problem::UnknownRobot { name: name.clone() },
            ));
        }
    }
    Ok(list
        .into_iter()
        .map(|r| {
            let overlay = overlays.get(&r.name);
            let key = if overlay.is_some() {
                format!("robots.{}", r.name)
            } else {
                format!("robots_from({file}).robots.{}", r.name)
            };
            let raw = match overlay {
                None => r.raw,
                Some(o) => RawRobot {
                    enabled: o.enabled.or(r.raw.enabled),
                    uri: o.uri.clone().or(r.raw.uri),
                    initial_position_m: o.initial_position_m.or(r.raw.initial_position_m),
                    offset_m: o.offset_m.or(r.raw.offset_m),
                    mocap_name: o.mocap_name.clone().or(r.raw.mocap_name),
                    robot_type: o.robot_type.clone().or(r.raw.robot_type),
                    firmware_params: overlay_params(
                        r.raw.firmware_params,
                        o.firmware_params.as_ref(),
                    ),
                    firmware_logging: o.firmware_logging.clone(),
                    node: o.node.clone().or(r.raw.node),
                },
            };
            Candidate {
                name: r.name,
                key,
                raw,
                mocap_enabled: r.mocap_enabled,
                battery_critical_v: r.battery_critical_v,
                imported: true,
                imported_logging: r
                    .logging_layers
                    .into_iter()
                    .map(|(k, l)| (format!("robots_from({file}).{k}"), l))
                    .collect(),
            }
        })
        .collect())
}

fn robot(
    c: Candidate,
    robot_types: &OrderedMap<RawRobotType>,
    radio: &RadioConfig,
    defaults: &RobotDefaults,
) -> Result<Robot, ConfigError> {
    let (default_hover_pwm, default_battery_v, leader_m) =
        (defaults.hover_pwm, defaults.battery_v, defaults.leader_m);
    let key = &c.key;
    let uri_text = c
        .raw
        .uri
        .ok_or_else(|| ConfigError::invalid(format!("{key}.uri"), Problem::Missing))?;
    let uri = Uri::parse(&uri_text)
        .map_err(|e| ConfigError::invalid(format!("{key}.uri"), Problem::Uri(e)))?;
    check_transport(&uri, radio).map_err(|p| ConfigError::invalid(format!("{key}.uri"), p))?;

    let robot_type = match &c.raw.robot_type {
        None => RobotType {
            name: "default".to_owned(),
            mass_kg: DEFAULT_MASS_KG,
            hover_thrust_pwm: default_hover_pwm,
        },
        Some(t) => match robot_types.get(t) {
            Some(rt) => RobotType {
                name: t.clone(),
                mass_kg: match rt.mass_kg {
                    Some(m) => finite_range(&format!("robot_types.{t}.mass_kg"), m, 0.005, 2.0)?,
                    None => DEFAULT_MASS_KG,
                },
                hover_thrust_pwm: rt.hover_thrust_pwm.unwrap_or(default_hover_pwm),
            },
            // A Crazyswarm2 type flockd has no physical data for: use the defaults.
            None if c.imported => RobotType {
                name: t.clone(),
                mass_kg: DEFAULT_MASS_KG,
                hover_thrust_pwm: default_hover_pwm,
            },
            None => {
                return Err(ConfigError::invalid(
                    format!("{key}.type"),
                    Problem::UnknownType { name: t.clone() },
                ))
            }
        },
    };

    let firmware_params =
        firmware_params(&format!("{key}.firmware_params"), c.raw.firmware_params)?;
    let type_logging = c
        .raw
        .robot_type
        .as_ref()
        .and_then(|t| Some((t, robot_types.get(t)?.firmware_logging.as_ref()?)));
    let mut layers: Vec<(String, Option<&RawFwLogging>)> = vec![(
        "firmware_logging".to_owned(),
        defaults.firmware_logging.as_ref(),
    )];
    layers.extend(c.imported_logging.iter().map(|(k, l)| (k.clone(), Some(l))));
    if let Some((t, l)) = type_logging {
        layers.push((format!("robot_types.{t}.firmware_logging"), Some(l)));
    }
    layers.push((
        format!("{key}.firmware_logging"),
        c.raw.firmware_logging.as_ref(),
    ));
    let firmware_logging = super::fwlog::resolve(&layers)?;
    // A critical voltage imported from crazyflies.yaml gets the range failsafe.battery_low_v has.
    let battery_low_v = match c.battery_critical_v {
        Some(v) if !(2.8..=4.2).contains(&v) => {
            return Err(ConfigError::invalid(
                format!("{key}.battery.voltage_critical"),
                Problem::OutOfRange {
                    value: v,
                    min: 2.8,
                    max: 4.2,
                },
            ))
        }
        Some(v) => v,
        None => default_battery_v,
    };
    let node = match c.raw.node {
        Some(n) if !valid_node_name(&n) => {
            return Err(ConfigError::invalid(
                format!("{key}.node"),
                Problem::Node(format!(
                    "`{n}` is not a radio-node name (1-32 letters, digits, `_` or `-`)"
                )),
            ))
        }
        n => n,
    };
    Ok(Robot {
        node,
        firmware_params,
        firmware_logging,
        mocap_name: c.raw.mocap_name.unwrap_or_else(|| c.name.clone()),
        // Not given: on the floor under its slot, leader + offset (distinct starts, since slots
        // are).
        initial_position_m: c.raw.initial_position_m.map(vec3).unwrap_or_else(|| {
            let o = c.raw.offset_m.map(vec3).unwrap_or_else(Vector3::zeros);
            Vector3::new(leader_m.x + o.x, leader_m.y + o.y, 0.0)
        }),
        offset_m: c.raw.offset_m.map(vec3).unwrap_or_else(Vector3::zeros),
        battery_low_v,
        name: c.name,
        uri,
        robot_type,
    })
}

/// Transport-level checks that need the radio section: a robot cannot be a broadcast URI, and a
/// Crazyradio 2.0 has no 250K and no channel above 100.
fn check_transport(uri: &Uri, radio: &RadioConfig) -> Result<(), Problem> {
    match uri {
        Uri::RadioBroadcast(_) => Err(Problem::BadTransport(
            "a robot needs a unicast radio:// URI, not radiobroadcast://",
        )),
        Uri::Radio(r) => {
            let Some(info) = radio.dongle(&r.dongle) else {
                return Ok(());
            };
            if info.kind != super::raw::DongleKind::Crazyradio2 {
                return Ok(());
            }
            if !r.channel.fits_crazyradio2() {
                return Err(Problem::DongleLimit {
                    what: format!("channel {}", r.channel),
                    dongle: r.dongle.to_string(),
                    hint: "; use channel 0..=100",
                });
            }
            if r.rate == DataRate::Dr250K {
                return Err(Problem::DongleLimit {
                    what: "data rate 250K".to_owned(),
                    dongle: r.dongle.to_string(),
                    hint: "; use 1M or 2M",
                });
            }
            Ok(())
        }
        Uri::Udp(_) | Uri::Usb(_) => Ok(()),
    }
}

fn check_unique(robots: &[Robot], radio: &RadioConfig) -> Result<(), ConfigError> {
    let mut addresses: HashMap<String, &str> = HashMap::new();
    let mut cf_ids: HashMap<(u8, u8), &str> = HashMap::new();
    let mut mocap: HashMap<&str, &str> = HashMap::new();
    for r in robots {
        let key = || format!("robots.{}", r.name);
        let link = match &r.uri {
            Uri::Radio(u) => Some(("address", format!("{} on channel {}", u.address, u.channel))),
            Uri::Udp(u) => Some(("UDP endpoint", format!("{}:{}", u.host, u.port))),
            Uri::Usb(u) => Some(("USB index", u.index.to_string())),
            Uri::RadioBroadcast(_) => None,
        };
        if let Some((what, value)) = link {
            if let Some(other) = addresses.insert(value.clone(), &r.name) {
                return Err(ConfigError::invalid(
                    format!("{}.uri", key()),
                    Problem::Duplicate {
                        what,
                        value,
                        other: other.to_owned(),
                    },
                ));
            }
        }
        if let (Uri::Radio(u), PoseStreaming::PackedBroadcast) = (&r.uri, radio.pose_streaming) {
            if let Some(other) = cf_ids.insert((u.channel.get(), u.address.cf_id()), &r.name) {
                return Err(ConfigError::invalid(
                    format!("{}.uri", key()),
                    Problem::Duplicate {
                        what: "packed-broadcast id (last address byte)",
                        value: format!("{:02X} on channel {}", u.address.cf_id(), u.channel),
                        other: other.to_owned(),
                    },
                ));
            }
        }
        if let Some(other) = mocap.insert(&r.mocap_name, &r.name) {
            return Err(ConfigError::invalid(
                format!("{}.mocap_name", key()),
                Problem::Duplicate {
                    what: "mocap name",
                    value: r.mocap_name.clone(),
                    other: other.to_owned(),
                },
            ));
        }
    }
    for (i, a) in robots.iter().enumerate() {
        for b in robots.iter().take(i) {
            let d = (a.offset_m - b.offset_m).xy().norm();
            if d < MIN_SLOT_SEPARATION_M {
                return Err(ConfigError::invalid(
                    format!("robots.{}.offset_m", a.name),
                    Problem::SlotsTooClose {
                        other: b.name.clone(),
                        distance_m: d,
                        min_m: MIN_SLOT_SEPARATION_M,
                    },
                ));
            }
            let d = (a.initial_position_m - b.initial_position_m).xy().norm();
            if d < MIN_SLOT_SEPARATION_M {
                return Err(ConfigError::invalid(
                    format!("robots.{}.initial_position_m", a.name),
                    Problem::StartsTooClose {
                        other: b.name.clone(),
                        distance_m: d,
                        min_m: MIN_SLOT_SEPARATION_M,
                    },
                ));
            }
        }
    }
    Ok(())
}

/// A radio node's name: 1-32 ASCII letters, digits, `_` or `-` (it is part of Zenoh keys).
pub fn valid_node_name(n: &str) -> bool {
    (1..=32).contains(&n.len())
        && n.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// The key of the radio-node lane a robot with `uri` is on: `radio-<dongle>`, or `udp` for the
/// node's other links.
pub fn node_lane_key(uri: &radio::uri::Uri) -> String {
    match uri {
        radio::uri::Uri::Radio(u) => format!("radio-{}", u.dongle),
        _ => "udp".to_owned(),
    }
}
