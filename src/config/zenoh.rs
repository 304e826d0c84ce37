//! The `zenoh:` section (off unless present): how the daemon joins a Zenoh network to publish
//! per-UAV pose and status and the swarm status, and to take operator commands as queries
//! (`crate::operator::zenoh`). Endpoints are TCP only (the transport flockd is built with); with
//! no `listen` and no `connect` entry no port is opened and multicast scouting stays off unless
//! asked for. Key expressions are named after Crazyswarm2's topics under an optional prefix.

use super::error::{ConfigError, Problem};
use super::raw::RawZenoh;
pub use super::raw::{ZenohCommands, ZenohMode};
use super::types::ZenohConfig;

fn bad(key: &str, why: String) -> ConfigError {
    ConfigError::invalid(format!("zenoh.{key}"), Problem::Zenoh(why))
}

fn endpoint(key: &str, e: &str) -> Result<String, ConfigError> {
    let Some(addr) = e.strip_prefix("tcp/") else {
        return Err(bad(
            key,
            format!("`{e}`: only TCP endpoints are supported, e.g. tcp/127.0.0.1:7447 or tcp/0.0.0.0:7447"),
        ));
    };
    let port_ok = addr
        .rsplit_once(':')
        .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
    if !port_ok {
        return Err(bad(key, format!("`{e}` is not tcp/<host>:<port>")));
    }
    Ok(e.to_owned())
}

fn rate(key: &str, v: Option<f64>, default: f64, max: f64) -> Result<f64, ConfigError> {
    let hz = v.unwrap_or(default);
    if !(0.1..=max).contains(&hz) {
        return Err(bad(key, format!("{hz} Hz is out of 0.1..={max}")));
    }
    Ok(hz)
}

/// The typed section, `None` when absent or `enabled: false`.
pub fn resolve(raw: Option<RawZenoh>) -> Result<Option<ZenohConfig>, ConfigError> {
    let Some(z) = raw else { return Ok(None) };
    if z.enabled == Some(false) {
        return Ok(None);
    }
    let listen = z
        .listen
        .unwrap_or_default()
        .iter()
        .enumerate()
        .map(|(k, e)| endpoint(&format!("listen[{k}]"), e))
        .collect::<Result<Vec<_>, _>>()?;
    let connect = z
        .connect
        .unwrap_or_default()
        .iter()
        .enumerate()
        .map(|(k, e)| endpoint(&format!("connect[{k}]"), e))
        .collect::<Result<Vec<_>, _>>()?;
    let mode = z.mode.unwrap_or(ZenohMode::Peer);
    if mode == ZenohMode::Client && connect.is_empty() {
        return Err(bad(
            "connect",
            "mode client needs at least one router to connect to, e.g. [tcp/192.168.1.10:7447]"
                .to_owned(),
        ));
    }
    let prefix = z.prefix.unwrap_or_default();
    let prefix_ok = prefix.is_empty()
        || (!prefix.starts_with('/')
            && !prefix.ends_with('/')
            && !prefix.contains("//")
            && prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '/')));
    if !prefix_ok {
        return Err(bad(
            "prefix",
            format!("`{prefix}`: use letters, digits, `_`, `-` and inner `/` only (e.g. lab1)"),
        ));
    }
    let pose_rate_hz = rate("pose_rate_hz", z.pose_rate_hz.map(|f| f.0), 50.0, 200.0)?;
    let status_rate_hz = rate("status_rate_hz", z.status_rate_hz.map(|f| f.0), 5.0, 50.0)?;
    if pose_rate_hz < 1.0 {
        return Err(bad(
            "pose_rate_hz",
            format!("{pose_rate_hz} Hz: at least 1 Hz (the publisher's period is also how long a stop waits)"),
        ));
    }
    if status_rate_hz > pose_rate_hz {
        return Err(bad(
            "status_rate_hz",
            format!("{status_rate_hz} Hz is above pose_rate_hz ({pose_rate_hz} Hz): statuses go out with every n-th pose"),
        ));
    }
    Ok(Some(ZenohConfig {
        mode,
        listen,
        connect,
        prefix,
        pose_rate_hz,
        status_rate_hz,
        commands: z.commands.unwrap_or(ZenohCommands::Safety),
        multicast_scouting: z.multicast_scouting.unwrap_or(false),
    }))
}

impl ZenohConfig {
    /// `key` under the prefix (`cf1/pose` → `lab1/cf1/pose`).
    pub fn key(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_owned()
        } else {
            format!("{}/{key}", self.prefix)
        }
    }

    /// True when the daemon opens or dials no network endpoint at all.
    pub fn opens_nothing(&self) -> bool {
        self.listen.is_empty() && self.connect.is_empty() && !self.multicast_scouting
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(yaml: &str) -> Result<Option<ZenohConfig>, ConfigError> {
        resolve(Some(serde_yaml::from_str(yaml).expect("yaml")))
    }

    #[test]
    fn defaults_open_nothing_and_accept_only_safety_commands() {
        let z = parse("{}").expect("ok").expect("on");
        assert!(z.opens_nothing());
        assert_eq!(z.commands, ZenohCommands::Safety);
        assert_eq!(z.key("cf1/pose"), "cf1/pose");
        assert!(parse("enabled: false").expect("ok").is_none());
        let z = parse("{prefix: lab1, listen: [tcp/127.0.0.1:7447]}")
            .expect("ok")
            .expect("on");
        assert_eq!(z.key("all/land"), "lab1/all/land");
        assert!(!z.opens_nothing());
    }

    #[test]
    fn bad_endpoints_modes_and_prefixes_are_named() {
        for (yaml, want) in [
            (
                "listen: [udp/0.0.0.0:7447]",
                "zenoh.listen[0]: `udp/0.0.0.0:7447`: only TCP",
            ),
            (
                "connect: [tcp/host]",
                "zenoh.connect[0]: `tcp/host` is not tcp/<host>:<port>",
            ),
            (
                "mode: client",
                "zenoh.connect: mode client needs at least one router",
            ),
            ("prefix: /lab", "zenoh.prefix: `/lab`"),
            (
                "pose_rate_hz: 500",
                "zenoh.pose_rate_hz: 500 Hz is out of 0.1..=200",
            ),
        ] {
            let e = parse(yaml).expect_err(yaml).to_string();
            assert!(e.contains(want), "{yaml}: {e}");
        }
        assert!(serde_yaml::from_str::<RawZenoh>("commands: everything").is_err());
    }
}
