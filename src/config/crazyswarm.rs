//! Reading a Crazyswarm2 `crazyflies.yaml` as the source of the robot list (`robots_from:`).
//! Only the keys flockd uses are typed (`enabled`, `uri`, `initial_position`, `type`,
//! `motion_capture`, `battery`, `firmware_params`, `firmware_logging`'s `enabled` and
//! `custom_topics`); Crazyswarm2's other keys (`firmware_logging.default_topics`, whose pose and
//! status flockd records itself, `broadcasts`, `role`, ...) are accepted and ignored because they
//! belong to Crazyswarm2's schema. `firmware_logging` layers (all, type, robot) are handed on
//! as layers and merged per topic like flockd's own (`super::fwlog`).
//! Precedence for `motion_capture` and `battery`: robot > type > `all`. `firmware_params`
//! (`group: { name: number }`) are merged per parameter with the same precedence; values that are
//! not numbers or booleans are ignored.

use serde::Deserialize;

use super::raw::{Finite, OrderedMap, RawFwLogging, RawFwTopic, RawRobot, Vec3};

/// The only `fileversion` accepted when the key is present.
pub const SUPPORTED_FILEVERSION: u64 = 3;

#[derive(Debug, Deserialize)]
struct CfFile {
    fileversion: Option<u64>,
    robots: OrderedMap<CfRobot>,
    #[serde(default)]
    robot_types: OrderedMap<CfSettings>,
    all: Option<CfSettings>,
}

#[derive(Debug, Deserialize)]
struct CfRobot {
    enabled: bool,
    uri: String,
    initial_position: Option<Vec3>,
    #[serde(rename = "type")]
    robot_type: Option<String>,
    #[serde(flatten)]
    settings: CfSettings,
}

#[derive(Debug, Default, Deserialize)]
struct CfSettings {
    motion_capture: Option<CfMocap>,
    battery: Option<CfBattery>,
    firmware_params: Option<OrderedMap<OrderedMap<serde_yaml::Value>>>,
    firmware_logging: Option<CfLogging>,
}

/// Crazyswarm2's `firmware_logging` (its `default_topics` are not read).
#[derive(Debug, Clone, Default, Deserialize)]
struct CfLogging {
    enabled: Option<bool>,
    custom_topics: Option<OrderedMap<RawFwTopic>>,
}

/// `firmware_params` of `layers` (highest precedence first) as `group.name` → number.
fn firmware_params(layers: &[Option<&CfSettings>]) -> Option<OrderedMap<Finite>> {
    let mut out: Vec<(String, Finite)> = Vec::new();
    for s in layers.iter().rev().flatten() {
        let Some(groups) = &s.firmware_params else {
            continue;
        };
        for (g, names) in &groups.0 {
            for (n, v) in &names.0 {
                let x = match v {
                    serde_yaml::Value::Number(x) => x.as_f64(),
                    serde_yaml::Value::Bool(b) => Some(f64::from(u8::from(*b))),
                    _ => None,
                };
                let Some(x) = x.filter(|x| x.is_finite()) else {
                    continue;
                };
                let key = format!("{g}.{n}");
                match out.iter_mut().find(|(k, _)| *k == key) {
                    Some(e) => e.1 = Finite(x),
                    None => out.push((key, Finite(x))),
                }
            }
        }
    }
    (!out.is_empty()).then_some(OrderedMap(out))
}

#[derive(Debug, Deserialize)]
struct CfMocap {
    enabled: Option<bool>,
    marker: Option<String>,
}

#[derive(Debug, Deserialize)]
struct CfBattery {
    voltage_warning: Option<Finite>,
    voltage_critical: Option<Finite>,
}

/// A robot as read from `crazyflies.yaml`, after precedence is applied.
#[derive(Debug, Clone)]
pub struct ImportedRobot {
    /// Robot name (the map key).
    pub name: String,
    /// Fields in flockd's raw form, so a flockd `robots:` overlay can be merged on top.
    pub raw: RawRobot,
    /// `motion_capture.enabled` (robot > type > all; default true).
    pub mocap_enabled: bool,
    /// `motion_capture.marker`, if any.
    pub marker: Option<String>,
    /// `battery.voltage_critical` (robot > type > all), if any.
    pub battery_critical_v: Option<f64>,
    /// `battery.voltage_warning` (robot > type > all), if any.
    pub battery_warning_v: Option<f64>,
    /// `firmware_logging` of `all`, the type and the robot (least specific first), each with
    /// its key path in the file.
    pub logging_layers: Vec<(String, RawFwLogging)>,
}

/// Why a `crazyflies.yaml` was refused (the caller adds the key path).
#[derive(Debug, thiserror::Error)]
pub enum CrazyswarmError {
    /// YAML syntax or schema error, with serde_yaml's path and line/column (cut).
    #[error("{0}")]
    Yaml(String),
    /// Too large or too deeply nested (`super::limits`).
    #[error("{0}")]
    Limits(String),
    /// An unsupported `fileversion`.
    #[error("fileversion {got} is not supported (expected {SUPPORTED_FILEVERSION})")]
    FileVersion {
        /// The version in the file.
        got: u64,
    },
    /// A robot names a type that is not in `robot_types`.
    #[error("robots.{robot}.type: unknown robot type `{robot_type}`")]
    UnknownType {
        /// Robot name.
        robot: String,
        /// The type it names.
        robot_type: String,
    },
}

impl From<serde_yaml::Error> for CrazyswarmError {
    fn from(e: serde_yaml::Error) -> Self {
        CrazyswarmError::Yaml(super::limits::cut(&e.to_string()))
    }
}

/// Parse a `crazyflies.yaml` text into robots in file order (all of them, enabled or not).
pub fn parse(text: &str) -> Result<Vec<ImportedRobot>, CrazyswarmError> {
    super::limits::check(text, "the robots_from file")
        .map_err(|e| CrazyswarmError::Limits(e.to_string()))?;
    let file: CfFile = serde_yaml::from_str(text)?;
    if let Some(got) = file.fileversion {
        if got != SUPPORTED_FILEVERSION {
            return Err(CrazyswarmError::FileVersion { got });
        }
    }
    let all = file.all.unwrap_or_default();
    let mut out = Vec::with_capacity(file.robots.0.len());
    for (name, robot) in file.robots.0 {
        let ty = match &robot.robot_type {
            Some(t) => {
                Some(
                    file.robot_types
                        .get(t)
                        .ok_or_else(|| CrazyswarmError::UnknownType {
                            robot: name.clone(),
                            robot_type: t.clone(),
                        })?,
                )
            }
            None => None,
        };
        let layers = [Some(&robot.settings), ty, Some(&all)];
        let mocap_enabled = pick(&layers, |s| s.motion_capture.as_ref()?.enabled).unwrap_or(true);
        let marker = pick(&layers, |s| s.motion_capture.as_ref()?.marker.clone());
        let battery_critical_v = pick(&layers, |s| s.battery.as_ref()?.voltage_critical);
        let battery_warning_v = pick(&layers, |s| s.battery.as_ref()?.voltage_warning);
        let keys = [
            format!("robots.{name}"),
            format!("robot_types.{}", robot.robot_type.as_deref().unwrap_or("")),
            "all".to_owned(),
        ];
        let logging_layers = layers
            .iter()
            .zip(keys)
            .rev()
            .filter_map(|(s, key)| {
                let l = s.and_then(|s| s.firmware_logging.clone())?;
                Some((
                    format!("{key}.firmware_logging"),
                    RawFwLogging {
                        enabled: l.enabled,
                        custom_topics: l.custom_topics,
                    },
                ))
            })
            .collect();
        out.push(ImportedRobot {
            raw: RawRobot {
                enabled: Some(robot.enabled),
                uri: Some(robot.uri),
                initial_position_m: robot.initial_position,
                offset_m: None,
                mocap_name: None,
                firmware_params: firmware_params(&layers),
                robot_type: robot.robot_type,
                firmware_logging: None,
                // Set by the flockd config's overlay (crazyflies.yaml has no radio nodes).
                node: None,
            },
            name,
            mocap_enabled,
            marker,
            battery_critical_v: battery_critical_v.map(|f| f.0),
            battery_warning_v: battery_warning_v.map(|f| f.0),
            logging_layers,
        });
    }
    Ok(out)
}

/// The first layer (robot, type, all) that sets a value.
fn pick<T>(layers: &[Option<&CfSettings>], get: impl Fn(&CfSettings) -> Option<T>) -> Option<T> {
    layers.iter().flatten().find_map(|s| get(s))
}
