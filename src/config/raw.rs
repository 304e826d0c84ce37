//! Stage 1 of config loading: serde structs that mirror the flockd YAML one to one
//! (`deny_unknown_fields` everywhere), plus the small serde helpers they use (`Finite`,
//! `OrderedMap`, `DongleKey`). No defaults and no cross-checks here: `validated.rs` does those.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

/// An `f64` that rejects NaN and ±∞ while deserializing (so the error carries the key path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finite(pub f64);

impl<'de> Deserialize<'de> for Finite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // The check runs inside the visitor so serde_yaml still knows the full key path.
        struct FiniteVisitor;
        impl Visitor<'_> for FiniteVisitor {
            type Value = Finite;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a finite number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Finite, E> {
                if v.is_finite() {
                    Ok(Finite(v))
                } else {
                    Err(E::custom(format_args!("expected a finite number, got {v}")))
                }
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Finite, E> {
                Ok(Finite(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Finite, E> {
                Ok(Finite(v as f64))
            }
        }
        d.deserialize_f64(FiniteVisitor)
    }
}

/// A YAML mapping kept in file order, with duplicate keys rejected.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderedMap<V>(pub Vec<(String, V)>);

impl<V> Default for OrderedMap<V> {
    fn default() -> Self {
        OrderedMap(Vec::new())
    }
}

impl<V> OrderedMap<V> {
    /// The entry with this key.
    pub fn get(&self, key: &str) -> Option<&V> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct MapVisitor<V>(PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for MapVisitor<V> {
            type Value = OrderedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a mapping")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out: Vec<(String, V)> = Vec::new();
                while let Some(key) = map.next_key::<String>()? {
                    if out.iter().any(|(k, _)| *k == key) {
                        return Err(de::Error::custom(format_args!("duplicate key `{key}`")));
                    }
                    let value = map.next_value::<V>()?;
                    out.push((key, value));
                }
                Ok(OrderedMap(out))
            }
        }
        d.deserialize_map(MapVisitor(PhantomData))
    }
}

/// A dongle named by index (`0`) or serial (`"A1B2C3D4E5"`); YAML integers and strings both work.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DongleKey(pub String);

impl<'de> Deserialize<'de> for DongleKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct KeyVisitor;
        impl Visitor<'_> for KeyVisitor {
            type Value = DongleKey;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a dongle index or serial")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<DongleKey, E> {
                Ok(DongleKey(v.to_string()))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<DongleKey, E> {
                Ok(DongleKey(v.to_string()))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<DongleKey, E> {
                Ok(DongleKey(v.to_owned()))
            }
        }
        d.deserialize_any(KeyVisitor)
    }
}

/// A dongle firmware version as written (`"0.53"`, `99.55`, `"1.x"`, `5.4`): YAML strings and
/// numbers both work; a number keeps its shortest text (`5.0` arrives as `"5"`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FirmwareKey(pub String);

impl<'de> Deserialize<'de> for FirmwareKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct FwVisitor;
        impl Visitor<'_> for FwVisitor {
            type Value = FirmwareKey;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a firmware version such as \"0.53\" or \"5.4\"")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<FirmwareKey, E> {
                Ok(FirmwareKey(v.to_string()))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<FirmwareKey, E> {
                Ok(FirmwareKey(v.to_string()))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<FirmwareKey, E> {
                Ok(FirmwareKey(v.to_string()))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<FirmwareKey, E> {
                Ok(FirmwareKey(v.to_owned()))
            }
        }
        d.deserialize_any(FwVisitor)
    }
}

/// A 3-vector in metres (or newtons), written `[x, y, z]`.
pub type Vec3 = [Finite; 3];

/// The whole flockd config file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// A Crazyswarm2 `crazyflies.yaml` (relative to this file) that supplies the robot list.
    pub robots_from: Option<String>,
    /// Robots by name, in graph order (or overlays on `robots_from` entries).
    pub robots: Option<OrderedMap<RawRobot>>,
    /// Robot types by name.
    pub robot_types: Option<OrderedMap<RawRobotType>>,
    /// Radio options.
    pub radio: Option<RawRadio>,
    /// Motion-capture source.
    pub mocap: RawMocap,
    /// Interaction graph and leader.
    pub graph: RawGraph,
    /// Consensus and hold-loop gains.
    pub controller: Option<RawController>,
    /// Trust-based edge weighting.
    pub trust: Option<RawTrust>,
    /// Failsafe thresholds.
    pub failsafe: Option<RawFailsafe>,
    /// Mission timings and script.
    pub mission: Option<RawMission>,
    /// Run recording.
    pub recording: Option<RawRecording>,
    /// Simulator scenario.
    pub scenario: Option<RawScenario>,
    /// Crazyflie parameters set at connect, `group.name` → number (every robot).
    pub firmware_params: Option<OrderedMap<Finite>>,
    /// Log blocks streamed by every robot (Crazyswarm2's `all.firmware_logging`).
    pub firmware_logging: Option<RawFwLogging>,
    /// Zenoh topics and command queries for other machines (off unless present).
    pub zenoh: Option<RawZenoh>,
}

/// One robot.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobot {
    pub enabled: Option<bool>,
    pub uri: Option<String>,
    pub initial_position_m: Option<Vec3>,
    pub offset_m: Option<Vec3>,
    pub mocap_name: Option<String>,
    #[serde(rename = "type")]
    pub robot_type: Option<String>,
    /// Crazyflie parameters set at connect for this robot (override the top-level ones).
    pub firmware_params: Option<OrderedMap<Finite>>,
    /// Log blocks of this robot (merged over its type's and the top-level ones per topic).
    pub firmware_logging: Option<RawFwLogging>,
    /// The radio node that serves its link (`flockd radio-node --node NAME`).
    pub node: Option<String>,
}

/// One robot type.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobotType {
    pub mass_kg: Option<Finite>,
    pub hover_thrust_pwm: Option<u16>,
    /// Log blocks of robots of this type.
    pub firmware_logging: Option<RawFwLogging>,
}

/// Which Crazyradio model a dongle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DongleKind {
    /// Crazyradio PA (nRF24LU1+): channels 0..=125, 250K/1M/2M.
    CrazyradioPa,
    /// Crazyradio 2.0 (nRF52840): channels 0..=100, no 250K, optional inline mode.
    #[serde(rename = "crazyradio2")]
    Crazyradio2,
}

/// The config's word for a value of one of these enums (`packed-broadcast`, `takeoff`, …): its
/// serde name, so what is printed is what is parsed.
pub fn word<T: Serialize>(v: &T) -> String {
    match serde_yaml::to_value(v) {
        Ok(serde_yaml::Value::String(s)) => s,
        _ => "?".to_owned(),
    }
}

impl std::fmt::Display for DongleKind {
    /// The config's word for it (`radio.dongles[].kind`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&word(self))
    }
}

/// How poses reach the Crazyflies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseStreaming {
    /// Packed external positions for several CFs per broadcast packet (no acks).
    PackedBroadcast,
    /// One external-pose packet per CF, acked.
    Unicast,
}

/// Radio section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRadio {
    pub dongles: Option<Vec<RawDongle>>,
    pub setpoint_rate_hz: Option<u32>,
    pub pose_streaming: Option<PoseStreaming>,
    pub pose_rate_hz: Option<u32>,
    pub broadcast_repeats: Option<u8>,
    pub link_lost_timeout_ms: Option<u64>,
}

/// What is known about one dongle.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDongle {
    pub dongle: DongleKey,
    pub kind: DongleKind,
    pub inline_mode: Option<bool>,
    pub firmware: Option<FirmwareKey>,
    pub spare_for: Option<DongleKey>,
}

/// Kind of motion-capture source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MocapKind {
    /// Vicon Tracker UDP object stream.
    ViconUdp,
    /// Vicon DataStream over TCP.
    ViconDatastream,
    /// The simulator's truth plus noise.
    Sim,
    /// A recorded capture.
    Replay,
}

/// Mocap section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMocap {
    pub kind: MocapKind,
    pub bind: Option<String>,
    pub allowed_sender: Option<String>,
    pub accept_any_sender: Option<bool>,
    pub server: Option<String>,
    #[serde(alias = "file")]
    pub replay_file: Option<String>,
    pub stale_frames: Option<u32>,
    pub rate_hz: Option<u32>,
    pub flight_volume: Option<RawBox>,
    pub max_speed_mps: Option<Finite>,
}

/// An axis-aligned box in the mocap frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBox {
    pub min_m: Vec3,
    pub max_m: Vec3,
}

/// Graph section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGraph {
    /// The matrix form: row i, column j = a_ij (robots in config order).
    pub adjacency: Option<Vec<Vec<Finite>>>,
    /// By name, both ways: `[cf1, cf2]` (weight 1) or `[cf1, cf2, 2.0]`.
    pub edges: Option<Vec<RawEdge>>,
    /// By name, one way: `[cf1, cf2]` = cf1 listens to cf2 (a_12).
    pub directed_edges: Option<Vec<RawEdge>>,
    /// A list (config order) or a map `{cf2: 3}` (unlisted: 0).
    pub pinning: RawPinning,
    pub leader_m: Vec3,
}

/// One named edge: `[a, b]` (weight 1) or `[a, b, w]`.
#[derive(Debug)]
pub enum RawEdge {
    /// `[a, b]`: weight 1.
    Pair(String, String),
    /// `[a, b, w]`.
    Weighted(String, String, Finite),
}

impl<'de> Deserialize<'de> for RawEdge {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A visitor (not `untagged`) so a bad edge keeps its key path and a readable message.
        struct EdgeVisitor;
        impl<'de> Visitor<'de> for EdgeVisitor {
            type Value = RawEdge;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an edge `[robot, robot]` or `[robot, robot, weight]`")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, mut s: A) -> Result<RawEdge, A::Error> {
                let a: String = s
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let b: String = s
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(1, &self))?;
                let w: Option<Finite> = s.next_element()?;
                if s.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(match w {
                    Some(w) => RawEdge::Weighted(a, b, w),
                    None => RawEdge::Pair(a, b),
                })
            }
        }
        d.deserialize_seq(EdgeVisitor)
    }
}

/// Pinning gains g_i: a list in config order, or a map by robot name (unlisted: 0).
#[derive(Debug)]
pub enum RawPinning {
    /// One per enabled robot, in config order.
    List(Vec<Finite>),
    /// By name; unlisted robots 0.
    Map(OrderedMap<Finite>),
}

impl<'de> Deserialize<'de> for RawPinning {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct PinVisitor;
        impl<'de> Visitor<'de> for PinVisitor {
            type Value = RawPinning;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a list of gains in robot order, or a map `robot: gain`")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, mut s: A) -> Result<RawPinning, A::Error> {
                let mut v = Vec::new();
                while let Some(g) = s.next_element::<Finite>()? {
                    v.push(g);
                }
                Ok(RawPinning::List(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawPinning, A::Error> {
                OrderedMap::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(RawPinning::Map)
            }
        }
        d.deserialize_any(PinVisitor)
    }
}

/// Controller section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub rate_hz: Option<u32>,
    pub lambda_per_s: Option<Finite>,
    pub q: Option<Vec<Vec<Finite>>>,
    pub r: Option<Vec<Vec<Finite>>>,
    pub tilt_limit_deg: Option<Finite>,
    pub k_pz: Option<Finite>,
    pub k_dz: Option<Finite>,
    pub k_iz: Option<Finite>,
    pub integral_limit_mps2: Option<Finite>,
    pub k_psi: Option<Finite>,
    pub yaw_rate_limit_deg_s: Option<Finite>,
    pub hover_thrust_pwm: Option<u16>,
    pub thrust_min_pwm: Option<u16>,
    pub thrust_max_pwm: Option<u16>,
    pub noise: Option<RawNoise>,
}

/// Measurement-noise assumption for the bound report.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNoise {
    pub sigma_pos_m: Option<Finite>,
    pub sigma_vel_mps: Option<Finite>,
    pub leader_bound_m: Option<Finite>,
}

/// Trust section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrust {
    pub enabled: Option<bool>,
    pub theta_m: Option<Finite>,
    pub eta_per_s: Option<Finite>,
    pub edges: Option<Vec<RawTrustEdge>>,
}

/// A per-edge θ override: `from` is the listening UAV i, `to` the neighbour j.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrustEdge {
    pub from: String,
    pub to: String,
    pub theta_m: Finite,
}

/// What to do when a UAV's link is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkLostAction {
    /// Land the whole swarm.
    Swarm,
    /// Land only the affected UAV.
    Uav,
}

/// Failsafe section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFailsafe {
    pub link_lost_action: Option<LinkLostAction>,
    pub mocap_stale_hold_ms: Option<u64>,
    pub mocap_stale_land_ms: Option<u64>,
    pub battery_low_v: Option<Finite>,
    pub loop_overrun_count: Option<u32>,
    pub onboard_landing: Option<bool>,
    pub onboard_landing_after_ms: Option<u64>,
}

/// A mission step's action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MissionAction {
    /// Ramp up to the take-off height.
    Takeoff,
    /// Hold the current slot without consensus.
    Hold,
    /// Run the consensus controller.
    Consensus,
    /// Land everyone.
    Land,
}

/// What starts the mission script on `flockd run`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MissionStart {
    /// The operator's take-off (key `t`, `flockd ctl takeoff`): nothing flies by itself.
    #[default]
    Operator,
    /// As soon as every Crazyflie is connected and tracked, with no operator action (printed
    /// as a warning at start; the simulator always starts this way).
    Auto,
}

/// Mission section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    pub start: Option<MissionStart>,
    pub takeoff_height_m: Option<Finite>,
    pub takeoff_duration_s: Option<Finite>,
    pub hover_hold_s: Option<Finite>,
    pub land_duration_s: Option<Finite>,
    pub script: Option<Vec<RawStep>>,
}

/// One mission step.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStep {
    pub at_s: Finite,
    #[serde(rename = "do")]
    pub action: MissionAction,
}

/// Recording section.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRecording {
    pub enabled: Option<bool>,
    pub out_dir: Option<String>,
    pub mcap: Option<bool>,
}

/// Scenario section (simulator only).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub seed: Option<u64>,
    pub firmware: Option<String>,
    pub duration_s: Option<Finite>,
    pub mocap_rate_hz: Option<u32>,
    pub noise: Option<RawScenarioNoise>,
    pub disturbances: Option<Vec<RawDisturbance>>,
    pub faults: Option<Vec<RawFault>>,
}

/// Kind of scripted fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The UAV's radio link is cut (no packet either way).
    LinkOutage,
    /// The UAV's radio link loses `loss` of the packets each way.
    LinkLoss,
    /// The UAV's mocap measurement is offset by `offset_m` (a biased agent).
    MocapBias,
    /// The UAV ignores its commands and holds its slot + `offset_m` (a stubborn agent).
    Stubborn,
    /// The whole mocap stream stops (no frames for anyone).
    MocapStop,
    /// The UAV's dongle is unplugged (every UAV on it loses its link).
    DongleUnplug,
}

/// One scripted fault.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFault {
    pub at_s: Finite,
    pub uav: Option<String>,
    pub kind: FaultKind,
    pub duration_s: Option<Finite>,
    pub loss: Option<Finite>,
    pub offset_m: Option<Vec3>,
}

/// Simulated measurement noise.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenarioNoise {
    pub sigma_pos_m: Option<Finite>,
    pub sigma_vel_mps: Option<Finite>,
    pub bounded_m: Option<Finite>,
    pub outlier_prob: Option<Finite>,
    pub outlier_m: Option<Finite>,
    pub dropout_prob: Option<Finite>,
    pub frame_drop_prob: Option<Finite>,
    pub delay_prob: Option<Finite>,
    pub delay_frames: Option<u32>,
}

/// Kind of scripted disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    /// Displace the UAV by `offset_m` over `duration_s`.
    Push,
    /// Apply `force_n` for `duration_s`.
    Pulse,
}

/// One scripted disturbance.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDisturbance {
    pub at_s: Finite,
    pub uav: String,
    pub kind: DisturbanceKind,
    pub offset_m: Option<Vec3>,
    pub force_n: Option<Vec3>,
    pub duration_s: Option<Finite>,
}

/// A `firmware_logging` section as written (`super::fwlog` resolves it).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFwLogging {
    /// Off switch for this layer and the layers below it.
    pub enabled: Option<bool>,
    /// Named blocks.
    pub custom_topics: Option<OrderedMap<RawFwTopic>>,
}

/// One custom topic as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFwTopic {
    /// Samples per second.
    pub frequency: Finite,
    /// Firmware log variables, `group.name`.
    pub vars: Vec<String>,
}

/// The `zenoh:` section as written (`super::zenoh` resolves it).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawZenoh {
    /// Default true when the section is present.
    pub enabled: Option<bool>,
    /// `peer` (default) or `client`.
    pub mode: Option<ZenohMode>,
    /// TCP endpoints to listen on (default none: no port opened).
    pub listen: Option<Vec<String>>,
    /// TCP endpoints (peers or routers) to connect to.
    pub connect: Option<Vec<String>>,
    /// Key prefix (`lab1` → `lab1/cf1/pose`); default none.
    pub prefix: Option<String>,
    /// `<uav>/pose` per second (default 50).
    pub pose_rate_hz: Option<Finite>,
    /// `<uav>/status` and `all/status` per second (default 5).
    pub status_rate_hz: Option<Finite>,
    /// Which command queries are accepted (default `safety`).
    pub commands: Option<ZenohCommands>,
    /// Zenoh's UDP multicast scouting (default false: no discovery traffic).
    pub multicast_scouting: Option<bool>,
}

/// Zenoh session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ZenohMode {
    /// A peer (talks to peers directly, or through routers it connects to).
    Peer,
    /// A client of the routers in `connect`.
    Client,
}

/// Which operator commands Zenoh queries may give.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ZenohCommands {
    /// None: publish only.
    None,
    /// Land, emergency land, kill, and landing one UAV (what makes a flight safer).
    Safety,
    /// Every command, take-off and consensus included (the same rules as the keys).
    All,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The printed word of each value parses back to it (check, the resolved record).
    #[test]
    fn words_are_the_parsed_names() {
        fn back<T: for<'de> Deserialize<'de> + Serialize + PartialEq + std::fmt::Debug>(v: T) {
            let w = word(&v);
            assert_eq!(serde_yaml::from_str::<T>(&w).unwrap(), v, "{w}");
        }
        back(PoseStreaming::PackedBroadcast);
        back(PoseStreaming::Unicast);
        back(LinkLostAction::Swarm);
        back(MissionAction::Takeoff);
        back(MissionAction::Consensus);
        back(MissionStart::Operator);
        back(DongleKind::Crazyradio2);
        assert_eq!(word(&DongleKind::CrazyradioPa), "crazyradio-pa");
        assert_eq!(word(&PoseStreaming::PackedBroadcast), "packed-broadcast");
    }
}
