//! Field-level checks shared by the section validators (`validate`, `mission`, `robots`): a value
//! in, a typed value or a [`ConfigError`] naming its key path out. Ranges, positive values,
//! durations, rates that divide 1 kHz, `firmware_params` names, robot-name lookup. No section
//! logic and no defaults here (those are in `validate` and `defaults`).

use std::time::Duration;

use nalgebra::Vector3;

use super::error::{ConfigError, Problem};
use super::raw::{self, Finite};
use super::types::RateHz;

pub(super) fn vec3(v: raw::Vec3) -> Vector3<f64> {
    let [x, y, z] = v;
    Vector3::new(x.0, y.0, z.0)
}

pub(super) fn finite_range(key: &str, v: Finite, min: f64, max: f64) -> Result<f64, ConfigError> {
    if v.0 < min || v.0 > max {
        return Err(ConfigError::invalid(
            key,
            Problem::OutOfRange {
                value: v.0,
                min,
                max,
            },
        ));
    }
    Ok(v.0)
}

pub(super) fn or_range(
    key: &str,
    v: Option<Finite>,
    default: f64,
    min: f64,
    max: f64,
) -> Result<f64, ConfigError> {
    match v {
        Some(v) => finite_range(key, v, min, max),
        None => Ok(default),
    }
}

pub(super) fn positive(
    key: &str,
    v: Option<Finite>,
    default: f64,
    max: f64,
) -> Result<f64, ConfigError> {
    match v {
        Some(Finite(x)) if x <= 0.0 => {
            Err(ConfigError::invalid(key, Problem::NotPositive { value: x }))
        }
        other => or_range(key, other, default, 0.0, max),
    }
}

pub(super) fn seconds(
    key: &str,
    v: Option<Finite>,
    default_s: f64,
    max_s: f64,
) -> Result<Duration, ConfigError> {
    let s = or_range(key, v, default_s, 0.0, max_s)?;
    Ok(Duration::from_secs_f64(s))
}

pub(super) fn int_range(key: &str, v: u64, min: u64, max: u64) -> Result<u64, ConfigError> {
    if v < min || v > max {
        return Err(ConfigError::invalid(
            key,
            Problem::IntOutOfRange { value: v, min, max },
        ));
    }
    Ok(v)
}

/// A rate 1..=1000 Hz that divides 1 kHz (and `of`, when given).
pub(super) fn rate(
    key: &str,
    v: Option<u32>,
    default: u32,
    of: Option<(u32, &'static str)>,
) -> Result<RateHz, ConfigError> {
    let hz = v.unwrap_or(default);
    int_range(key, u64::from(hz), 1, 1000)?;
    if 1000 % hz != 0 {
        return Err(ConfigError::invalid(
            key,
            Problem::NotDivisor {
                value: hz,
                of: 1000,
                what: "periods must be whole milliseconds",
            },
        ));
    }
    if let Some((of, what)) = of {
        if of % hz != 0 {
            return Err(ConfigError::invalid(
                key,
                Problem::NotDivisor {
                    value: hz,
                    of,
                    what,
                },
            ));
        }
    }
    Ok(RateHz(hz))
}

/// A `firmware_params` map checked: keys `group.name` (each part 1..=26 bytes, no NUL).
pub(super) fn firmware_params(
    key: &str,
    m: Option<raw::OrderedMap<raw::Finite>>,
) -> Result<Vec<(String, f64)>, ConfigError> {
    let mut out = Vec::new();
    for (name, v) in m.map(|m| m.0).unwrap_or_default() {
        let ok = match name.split_once('.') {
            Some((g, n)) => {
                let part = |p: &str| (1..=26).contains(&p.len()) && !p.contains(['\0', '.']);
                part(g) && part(n)
            }
            None => false,
        };
        if !ok {
            return Err(ConfigError::invalid(
                format!("{key}.{name}"),
                Problem::BadParamName { name },
            ));
        }
        out.push((name, v.0));
    }
    Ok(out)
}

/// `base` with `over`'s entries replacing same-named ones (appended when new).
pub(super) fn merge_params(base: &[(String, f64)], over: &[(String, f64)]) -> Vec<(String, f64)> {
    let mut out = base.to_vec();
    for (n, v) in over {
        match out.iter_mut().find(|(m, _)| m == n) {
            Some(e) => e.1 = *v,
            None => out.push((n.clone(), *v)),
        }
    }
    out
}

pub(super) fn order(key: &str, msg: String) -> ConfigError {
    ConfigError::invalid(key, Problem::Order(msg))
}

pub(super) fn index_of(key: &str, names: &[&str], name: &str) -> Result<usize, ConfigError> {
    names.iter().position(|n| *n == name).ok_or_else(|| {
        ConfigError::invalid(
            key,
            Problem::UnknownRobot {
                name: name.to_owned(),
            },
        )
    })
}
