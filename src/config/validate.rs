//! Stage 2 of config loading: `RawConfig` → `Config`. Applies the (safe) defaults (from
//! `defaults`), checks ranges (with the helpers in `fields`) and cross-references, and checks the
//! graph against the paper's Assumptions 1–2. Every error names its key path.

use std::net::{IpAddr, SocketAddr};
use std::path::Path;
use std::time::Duration;

use nalgebra::{DMatrix, DVector, Matrix2, Vector3};

use super::defaults::*;
use super::dongle::{DongleFirmware, CR2_FIRMWARE_VALUES, PA_FIRMWARE_VALUES};
use super::error::{ConfigError, Problem};
use super::fields::{
    firmware_params, index_of, int_range, merge_params, or_range, order, positive, rate, vec3,
};
use super::graph::{Graph, GraphViolation};
use super::raw::{self, Finite, MocapKind, PoseStreaming, RawConfig};
use super::types::*;

/// Validate a raw config whose relative paths are relative to `base_dir`; the radio budget is
/// checked when `check_budget` (always, except for `flockd check --plan`).
pub(crate) fn validate(
    raw: RawConfig,
    base_dir: &Path,
    check_budget: bool,
) -> Result<Config, ConfigError> {
    let controller_raw = raw.controller;
    let control_rate = rate(
        "controller.rate_hz",
        controller_raw.as_ref().and_then(|c| c.rate_hz),
        DEFAULT_CONTROL_RATE_HZ,
        None,
    )?;
    let radio = radio_section(raw.radio, control_rate)?;
    let hover_pwm = controller_raw
        .as_ref()
        .and_then(|c| c.hover_thrust_pwm)
        .unwrap_or(DEFAULT_HOVER_THRUST_PWM);
    let failsafe = failsafe_section(raw.failsafe)?;
    let (robots, disabled_robots) = super::robots::build(
        raw.robots_from.as_deref(),
        raw.robots,
        &raw.robot_types.unwrap_or_default(),
        base_dir,
        &radio,
        &super::robots::RobotDefaults {
            hover_pwm,
            battery_v: failsafe.battery_low_v,
            leader_m: vec3(raw.graph.leader_m),
            firmware_logging: raw.firmware_logging.clone(),
        },
    )?;
    for r in &robots {
        if let radio::uri::Uri::Radio(u) = &r.uri {
            if let Some(p) = radio.dongle(&u.dongle).and_then(|d| d.spare_for) {
                return Err(ConfigError::invalid(
                    format!("robots.{}.uri", r.name),
                    Problem::Order(format!(
                        "dongle {} is the spare of dongle {p}: the robot's URI must name dongle {p}",
                        u.dongle
                    )),
                ));
            }
        }
    }
    let top_params = firmware_params("firmware_params", raw.firmware_params)?;
    let mut robots = robots;
    for r in &mut robots {
        r.firmware_params = merge_params(&top_params, &r.firmware_params);
        // The Kalman filter is what fuses the streamed mocap poses; the onboard landing
        // (failsafe.onboard_landing) flies on it. Firmware defaults to the complementary
        // filter without a positioning deck, so it is set at every connect unless the config
        // sets it.
        if !r
            .firmware_params
            .iter()
            .any(|(n, _)| n == "stabilizer.estimator")
        {
            r.firmware_params
                .push(("stabilizer.estimator".to_owned(), 2.0));
        }
    }
    // Each log packet rides on the ack of an uplink packet: a Crazyflie cannot send more of them
    // than it is polled (its setpoints), or its TX queue fills and samples are lost.
    let polled_hz = f64::from(radio.setpoint_rate_hz.get());
    for r in &robots {
        let need_hz = super::fwlog::downlink_rate_hz(&r.firmware_logging);
        if !r.firmware_logging.is_empty() && need_hz > polled_hz {
            return Err(ConfigError::invalid(
                format!("robots.{}.firmware_logging", r.name),
                Problem::FirmwareLogging(format!(
                    "needs {need_hz:.0} log packets/s ({:.0} Hz of flockd's telemetry + the topics) but the Crazyflie is polled only {polled_hz:.0} times/s (radio.setpoint_rate_hz), and each log packet rides on one ack: lower the topics' frequency or merge topics",
                    super::fwlog::TELEMETRY_RATE_HZ
                )),
            ));
        }
    }
    let names: Vec<&str> = robots.iter().map(|r| r.name.as_str()).collect();
    let graph = graph_section(raw.graph, &names, &disabled_robots)?;
    super::analysis::check_lemma1(&graph)?;
    let controller = controller_section(controller_raw, control_rate)?;
    check_type_hover(&robots, &controller)?;
    let trust = trust_section(raw.trust, &graph, &names, control_rate)?;
    let mocap = mocap_section(raw.mocap, base_dir)?;
    let mission = super::mission::mission_section(raw.mission, &graph)?;
    super::mission::check_volume(&mocap.flight_volume, &robots, &graph, &mission)?;
    let recording = RecordingConfig {
        enabled: raw
            .recording
            .as_ref()
            .and_then(|r| r.enabled)
            .unwrap_or(true),
        mcap: raw.recording.as_ref().and_then(|r| r.mcap).unwrap_or(false),
        out_dir: raw
            .recording
            .and_then(|r| r.out_dir)
            .unwrap_or_else(|| DEFAULT_OUT_DIR.to_owned())
            .into(),
    };
    let zenoh = super::zenoh::resolve(raw.zenoh)?;
    nodes_check(&robots, zenoh.as_ref())?;
    let scenario = raw
        .scenario
        .map(|s| super::mission::scenario_section(s, &names))
        .transpose()?;
    if check_budget {
        super::analysis::check_radio_budget(&radio, &robots, control_rate.get())?;
    }
    Ok(Config {
        base_dir: base_dir.to_path_buf(),
        robots,
        disabled_robots,
        radio,
        mocap,
        graph,
        controller,
        trust,
        failsafe,
        mission,
        recording,
        scenario,
        zenoh,
    })
}

fn radio_section(
    r: Option<raw::RawRadio>,
    control_rate: RateHz,
) -> Result<RadioConfig, ConfigError> {
    let r = r.unwrap_or(raw::RawRadio {
        dongles: None,
        setpoint_rate_hz: None,
        pose_streaming: None,
        pose_rate_hz: None,
        broadcast_repeats: None,
        link_lost_timeout_ms: None,
    });
    let mut dongles: Vec<DongleInfo> = Vec::new();
    for (k, d) in r.dongles.unwrap_or_default().into_iter().enumerate() {
        let key = format!("radio.dongles[{k}]");
        let selector = d
            .dongle
            .0
            .parse()
            .map_err(|e| ConfigError::invalid(format!("{key}.dongle"), Problem::Uri(e)))?;
        if let Some(prev) = dongles
            .iter()
            .find(|p: &&DongleInfo| p.selector == selector)
        {
            return Err(ConfigError::invalid(
                format!("{key}.dongle"),
                Problem::Duplicate {
                    what: "dongle",
                    value: prev.selector.to_string(),
                    other: "an earlier entry".to_owned(),
                },
            ));
        }
        if d.inline_mode == Some(true) && d.kind != DongleKind::Crazyradio2 {
            return Err(ConfigError::invalid(
                format!("{key}.inline_mode"),
                Problem::NotAllowed {
                    context: "for a crazyradio-pa (inline mode is Crazyradio 2.0 firmware 5.1+)",
                },
            ));
        }
        let firmware = d
            .firmware
            .map(|f| {
                let (kind, accepted) = match d.kind {
                    DongleKind::CrazyradioPa => ("crazyradio-pa", PA_FIRMWARE_VALUES),
                    DongleKind::Crazyradio2 => ("crazyradio2", CR2_FIRMWARE_VALUES),
                };
                DongleFirmware::parse(d.kind, &f.0).ok_or_else(|| {
                    ConfigError::invalid(
                        format!("{key}.firmware"),
                        Problem::UnknownFirmware {
                            value: f.0.clone(),
                            kind,
                            accepted,
                        },
                    )
                })
            })
            .transpose()?;
        if d.inline_mode == Some(true) && firmware.is_some_and(|f| !f.has_inline()) {
            return Err(ConfigError::invalid(
                format!("{key}.inline_mode"),
                Problem::NotAllowed {
                    context: "with this firmware (inline mode is Crazyradio 2.0 firmware 5.1+)",
                },
            ));
        }
        let spare_for = d
            .spare_for
            .map(|s| {
                s.0.parse::<radio::uri::DongleSelector>()
                    .map_err(|e| ConfigError::invalid(format!("{key}.spare_for"), Problem::Uri(e)))
            })
            .transpose()?;
        dongles.push(DongleInfo {
            selector,
            kind: d.kind,
            inline_mode: d.inline_mode.unwrap_or(false),
            firmware,
            spare_for,
        });
    }
    check_spares(&dongles)?;
    let setpoint_rate_hz = rate(
        "radio.setpoint_rate_hz",
        r.setpoint_rate_hz,
        DEFAULT_SETPOINT_RATE_HZ.min(control_rate.get()),
        Some((
            control_rate.get(),
            "controller.rate_hz; setpoints go out on control ticks",
        )),
    )?;
    let pose_rate_hz = rate(
        "radio.pose_rate_hz",
        r.pose_rate_hz,
        DEFAULT_POSE_RATE_HZ.min(control_rate.get()),
        Some((
            control_rate.get(),
            "controller.rate_hz; poses go out on control ticks",
        )),
    )?;
    let repeats = int_range(
        "radio.broadcast_repeats",
        u64::from(r.broadcast_repeats.unwrap_or(DEFAULT_BROADCAST_REPEATS)),
        1,
        5,
    )?;
    let timeout_ms = int_range(
        "radio.link_lost_timeout_ms",
        r.link_lost_timeout_ms
            .unwrap_or(DEFAULT_LINK_LOST_TIMEOUT_MS),
        20,
        400,
    )?;
    Ok(RadioConfig {
        dongles,
        setpoint_rate_hz,
        pose_streaming: r.pose_streaming.unwrap_or(PoseStreaming::PackedBroadcast),
        pose_rate_hz,
        broadcast_repeats: u8::try_from(repeats).unwrap_or(DEFAULT_BROADCAST_REPEATS),
        link_lost_timeout: Duration::from_millis(timeout_ms),
    })
}

fn socket(key: &str, text: &str, default_port: u16) -> Result<SocketAddr, ConfigError> {
    if let Ok(a) = text.parse::<SocketAddr>() {
        return Ok(a);
    }
    match text.parse::<IpAddr>() {
        Ok(ip) => Ok(SocketAddr::new(ip, default_port)),
        Err(_) => Err(ConfigError::invalid(
            key,
            Problem::BadAddress {
                value: text.to_owned(),
                expected: "an IP address or IP:port",
            },
        )),
    }
}

fn mocap_section(m: raw::RawMocap, base_dir: &Path) -> Result<MocapConfig, ConfigError> {
    let not_for = |key: &str, present: bool, context: &'static str| {
        if present {
            Err(ConfigError::invalid(key, Problem::NotAllowed { context }))
        } else {
            Ok(())
        }
    };
    let source =
        match m.kind {
            MocapKind::ViconUdp => {
                not_for(
                    "mocap.server",
                    m.server.is_some(),
                    "for mocap kind vicon-udp (use bind)",
                )?;
                not_for(
                    "mocap.replay_file",
                    m.replay_file.is_some(),
                    "for mocap kind vicon-udp",
                )?;
                let bind = match &m.bind {
                    Some(b) => socket("mocap.bind", b, DEFAULT_VICON_UDP_PORT)?,
                    None => SocketAddr::from(([127, 0, 0, 1], DEFAULT_VICON_UDP_PORT)),
                };
                // Whom to believe is named, never derived from the bind address (a Vicon PC sends
                // from its own address, not ours).
                let bad = |s: &String| {
                    ConfigError::invalid(
                        "mocap.allowed_sender",
                        Problem::BadAddress {
                            value: s.clone(),
                            expected: "the Vicon PC's IP address, or IP:port",
                        },
                    )
                };
                let (allowed_sender, allowed_port) =
                    match (&m.allowed_sender, m.accept_any_sender.unwrap_or(false)) {
                        (Some(_), true) => {
                            return Err(ConfigError::invalid(
                                "mocap.accept_any_sender",
                                Problem::NotAllowed {
                                    context: "together with mocap.allowed_sender (choose one)",
                                },
                            ))
                        }
                        (Some(s), false) => match s.parse::<SocketAddr>() {
                            Ok(a) => (Some(a.ip()), Some(a.port())),
                            Err(_) => (Some(s.parse::<IpAddr>().map_err(|_| bad(s))?), None),
                        },
                        (None, true) => (None, None),
                        (None, false) => return Err(ConfigError::invalid(
                            "mocap.allowed_sender",
                            Problem::Order(
                                "is required for mocap kind vicon-udp: the Vicon PC's IP address \
                                 (or IP:port) whose datagrams are believed; or set \
                                 mocap.accept_any_sender: true to accept any sender (then any \
                                 process that can reach mocap.bind steers the UAVs)"
                                    .to_owned(),
                            ),
                        )),
                    };
                MocapSource::ViconUdp {
                    bind,
                    allowed_sender,
                    allowed_port,
                }
            }
            MocapKind::ViconDatastream => {
                not_for(
                    "mocap.bind",
                    m.bind.is_some(),
                    "for mocap kind vicon-datastream (use server)",
                )?;
                not_for(
                    "mocap.allowed_sender",
                    m.allowed_sender.is_some(),
                    "for mocap kind vicon-datastream",
                )?;
                not_for(
                    "mocap.accept_any_sender",
                    m.accept_any_sender.is_some(),
                    "for mocap kind vicon-datastream",
                )?;
                not_for(
                    "mocap.replay_file",
                    m.replay_file.is_some(),
                    "for mocap kind vicon-datastream",
                )?;
                let server = m
                    .server
                    .as_deref()
                    .ok_or_else(|| ConfigError::invalid("mocap.server", Problem::Missing))?;
                MocapSource::ViconDataStream {
                    server: socket("mocap.server", server, DEFAULT_DATASTREAM_PORT)?,
                }
            }
            MocapKind::Sim | MocapKind::Replay => {
                let context = if m.kind == MocapKind::Sim {
                    "for mocap kind sim"
                } else {
                    "for mocap kind replay"
                };
                not_for("mocap.bind", m.bind.is_some(), context)?;
                not_for("mocap.allowed_sender", m.allowed_sender.is_some(), context)?;
                not_for(
                    "mocap.accept_any_sender",
                    m.accept_any_sender.is_some(),
                    context,
                )?;
                not_for("mocap.server", m.server.is_some(), context)?;
                if m.kind == MocapKind::Sim {
                    not_for("mocap.replay_file", m.replay_file.is_some(), context)?;
                    MocapSource::Sim
                } else {
                    let file = m.replay_file.ok_or_else(|| {
                        ConfigError::invalid("mocap.replay_file", Problem::Missing)
                    })?;
                    MocapSource::Replay {
                        file: base_dir.join(file),
                    }
                }
            }
        };
    let stale_frames = int_range(
        "mocap.stale_frames",
        u64::from(m.stale_frames.unwrap_or(DEFAULT_STALE_FRAMES)),
        1,
        50,
    )?;
    let rate_hz = int_range(
        "mocap.rate_hz",
        u64::from(m.rate_hz.unwrap_or(DEFAULT_MOCAP_RATE_HZ)),
        1,
        2000,
    )?;
    let flight_volume = match m.flight_volume {
        None => FlightVolume {
            min_m: Vector3::from(DEFAULT_VOLUME_MIN_M),
            max_m: Vector3::from(DEFAULT_VOLUME_MAX_M),
        },
        Some(b) => {
            let (min_m, max_m) = (vec3(b.min_m), vec3(b.max_m));
            for (axis, (lo, hi)) in ["x", "y", "z"].iter().zip(min_m.iter().zip(max_m.iter())) {
                if lo >= hi {
                    return Err(order(
                        "mocap.flight_volume",
                        format!("min_m {axis} = {lo} must be below max_m {axis} = {hi}"),
                    ));
                }
            }
            FlightVolume { min_m, max_m }
        }
    };
    Ok(MocapConfig {
        source,
        stale_frames: u32::try_from(stale_frames).unwrap_or(DEFAULT_STALE_FRAMES),
        rate_hz: u32::try_from(rate_hz).unwrap_or(DEFAULT_MOCAP_RATE_HZ),
        flight_volume,
        max_speed_mps: positive(
            "mocap.max_speed_mps",
            m.max_speed_mps,
            DEFAULT_MAX_SPEED_MPS,
            20.0,
        )?,
    })
}

/// The adjacency by robot name (`edges` both ways, `directed_edges` one way): an edge to a
/// disabled robot is dropped, so disabling or adding a robot needs no matrix edits.
fn named_adjacency(
    edges: Option<Vec<raw::RawEdge>>,
    directed: Option<Vec<raw::RawEdge>>,
    names: &[&str],
    disabled: &[String],
) -> Result<Vec<f64>, ConfigError> {
    let n = names.len();
    let mut a = vec![0.0; n * n];
    let lists = [
        ("graph.edges", edges, true),
        ("graph.directed_edges", directed, false),
    ];
    for (key, list, both) in lists {
        for (k, e) in list.unwrap_or_default().into_iter().enumerate() {
            let key = format!("{key}[{k}]");
            let (from, to, w) = match e {
                raw::RawEdge::Pair(a, b) => (a, b, 1.0),
                raw::RawEdge::Weighted(a, b, w) => (a, b, w.0),
            };
            let index = |name: &str| -> Result<Option<usize>, ConfigError> {
                match names.iter().position(|x| *x == name) {
                    Some(i) => Ok(Some(i)),
                    None if disabled.iter().any(|d| d == name) => Ok(None),
                    None => Err(ConfigError::invalid(
                        key.clone(),
                        Problem::UnknownRobot {
                            name: name.to_owned(),
                        },
                    )),
                }
            };
            let (Some(i), Some(j)) = (index(&from)?, index(&to)?) else {
                continue; // a disabled robot's edge
            };
            if w < 0.0 {
                return Err(ConfigError::invalid(key, Problem::Negative { value: w }));
            }
            if i == j {
                return Err(ConfigError::invalid(
                    key,
                    Problem::SelfLoop {
                        robot: from,
                        value: w,
                    },
                ));
            }
            let mut set = |i: usize, j: usize| -> Result<(), ConfigError> {
                let slot = a.get_mut(i * n + j).ok_or_else(|| {
                    ConfigError::invalid(key.clone(), Problem::Order("index".into()))
                })?;
                if *slot != 0.0 {
                    return Err(ConfigError::invalid(
                        key.clone(),
                        Problem::Duplicate {
                            what: "edge",
                            value: format!(
                                "{} -> {}",
                                names.get(i).copied().unwrap_or("?"),
                                names.get(j).copied().unwrap_or("?")
                            ),
                            other: "an earlier entry".to_owned(),
                        },
                    ));
                }
                *slot = w;
                Ok(())
            };
            set(i, j)?;
            if both {
                set(j, i)?;
            }
        }
    }
    Ok(a)
}

fn graph_section(
    g: raw::RawGraph,
    names: &[&str],
    disabled: &[String],
) -> Result<Graph, ConfigError> {
    let n = names.len();
    let entries = match (g.adjacency, g.edges.is_some() || g.directed_edges.is_some()) {
        (Some(_), true) => {
            return Err(ConfigError::invalid(
                "graph",
                Problem::Order(
                    "give the graph either as `adjacency` (a matrix) or as `edges`/\
                     `directed_edges` (by robot name), not both"
                        .into(),
                ),
            ))
        }
        (Some(m), false) => matrix_adjacency(&m, names)?,
        (None, true) => named_adjacency(g.edges, g.directed_edges, names, disabled)?,
        (None, false) => return Err(ConfigError::invalid("graph.edges", Problem::Missing)),
    };
    let pinning: Vec<f64> = match g.pinning {
        raw::RawPinning::List(p) => {
            if p.len() != n {
                return Err(ConfigError::invalid(
                    "graph.pinning",
                    Problem::Length {
                        got: p.len(),
                        expected: n,
                        what: "one gain per enabled robot; or give a map by name, e.g. {cf2: 3}",
                    },
                ));
            }
            p.iter().map(|x| x.0).collect()
        }
        raw::RawPinning::Map(m) => {
            let mut p = vec![0.0; n];
            for (name, gain) in m.0 {
                match names.iter().position(|x| *x == name) {
                    Some(i) => {
                        if let Some(s) = p.get_mut(i) {
                            *s = gain.0;
                        }
                    }
                    None if disabled.contains(&name) => {}
                    None => {
                        return Err(ConfigError::invalid(
                            format!("graph.pinning.{name}"),
                            Problem::UnknownRobot { name },
                        ))
                    }
                }
            }
            p
        }
    };
    for (i, p) in pinning.iter().enumerate() {
        if *p < 0.0 {
            let who = names.get(i).copied().unwrap_or("?");
            return Err(ConfigError::invalid(
                format!("graph.pinning.{who}"),
                Problem::Negative { value: *p },
            ));
        }
    }
    let adjacency = DMatrix::from_row_iterator(n, n, entries);
    let pinning = DVector::from_iterator(n, pinning);
    Graph::new(adjacency, pinning, vec3(g.leader_m)).map_err(|v| match v {
        GraphViolation::NoPinned => ConfigError::invalid("graph.pinning", Problem::NoPinned),
        GraphViolation::Unreachable(idx) => ConfigError::invalid(
            "graph",
            Problem::Unreachable {
                names: idx
                    .iter()
                    .filter_map(|&i| names.get(i))
                    .map(|s| (*s).to_owned())
                    .collect(),
            },
        ),
    })
}

/// The matrix form, checked: one row of `n` per enabled robot, no negatives, zero diagonal.
fn matrix_adjacency(m: &[Vec<raw::Finite>], names: &[&str]) -> Result<Vec<f64>, ConfigError> {
    let n = names.len();
    if m.len() != n {
        return Err(ConfigError::invalid(
            "graph.adjacency",
            Problem::Length {
                got: m.len(),
                expected: n,
                what: "one row per enabled robot",
            },
        ));
    }
    let mut entries = Vec::with_capacity(n * n);
    for (i, row) in m.iter().enumerate() {
        if row.len() != n {
            return Err(ConfigError::invalid(
                "graph.adjacency",
                Problem::RowLength {
                    row: i,
                    got: row.len(),
                    expected: n,
                },
            ));
        }
        for (j, a) in row.iter().enumerate() {
            let key = format!("graph.adjacency[{i}][{j}]");
            if a.0 < 0.0 {
                return Err(ConfigError::invalid(key, Problem::Negative { value: a.0 }));
            }
            if i == j && a.0 != 0.0 {
                let robot = names.get(i).copied().unwrap_or_default().to_owned();
                return Err(ConfigError::invalid(
                    key,
                    Problem::SelfLoop { robot, value: a.0 },
                ));
            }
            entries.push(a.0);
        }
    }
    Ok(entries)
}

fn matrix2(
    key: &str,
    rows: Option<Vec<Vec<Finite>>>,
    diag: f64,
) -> Result<Matrix2<f64>, ConfigError> {
    let Some(rows) = rows else {
        return Ok(Matrix2::identity() * diag);
    };
    if rows.len() != 2 {
        return Err(ConfigError::invalid(
            key,
            Problem::Length {
                got: rows.len(),
                expected: 2,
                what: "a 2x2 matrix",
            },
        ));
    }
    let mut e = Vec::with_capacity(4);
    for (i, row) in rows.iter().enumerate() {
        if row.len() != 2 {
            return Err(ConfigError::invalid(
                key,
                Problem::RowLength {
                    row: i,
                    got: row.len(),
                    expected: 2,
                },
            ));
        }
        e.extend(row.iter().map(|f| f.0));
    }
    let m = Matrix2::from_row_iterator(e);
    let asym = (m - m.transpose()).amax();
    if asym > 1e-9 * m.amax().max(1.0) {
        return Err(ConfigError::invalid(
            key,
            Problem::NotSpd {
                reason: format!("but it is not symmetric ({} vs {})", m.m12, m.m21),
            },
        ));
    }
    let eig = m.symmetric_eigenvalues();
    let min = eig.min();
    if min <= 0.0 {
        return Err(ConfigError::invalid(
            key,
            Problem::NotSpd {
                reason: format!("but its smallest eigenvalue is {min}"),
            },
        ));
    }
    Ok(m)
}

fn controller_section(
    c: Option<raw::RawController>,
    rate_hz: RateHz,
) -> Result<ControllerConfig, ConfigError> {
    let c = c.unwrap_or(raw::RawController {
        rate_hz: None,
        lambda_per_s: None,
        q: None,
        r: None,
        tilt_limit_deg: None,
        k_pz: None,
        k_dz: None,
        k_iz: None,
        integral_limit_mps2: None,
        k_psi: None,
        yaw_rate_limit_deg_s: None,
        hover_thrust_pwm: None,
        thrust_min_pwm: None,
        thrust_max_pwm: None,
        noise: None,
    });
    let hover = c.hover_thrust_pwm.unwrap_or(DEFAULT_HOVER_THRUST_PWM);
    let tmin = c.thrust_min_pwm.unwrap_or(DEFAULT_THRUST_MIN_PWM);
    let tmax = c.thrust_max_pwm.unwrap_or(DEFAULT_THRUST_MAX_PWM);
    if !(tmin < hover && hover < tmax) {
        return Err(order(
            "controller.hover_thrust_pwm",
            format!("must lie strictly between thrust_min_pwm {tmin} and thrust_max_pwm {tmax}, got {hover}"),
        ));
    }
    let noise = c.noise.unwrap_or(raw::RawNoise {
        sigma_pos_m: None,
        sigma_vel_mps: None,
        leader_bound_m: None,
    });
    Ok(ControllerConfig {
        rate_hz,
        lambda_per_s: positive(
            "controller.lambda_per_s",
            c.lambda_per_s,
            DEFAULT_LAMBDA_PER_S,
            20.0,
        )?,
        q: matrix2("controller.q", c.q, DEFAULT_Q_DIAG)?,
        r: matrix2("controller.r", c.r, DEFAULT_R_DIAG)?,
        tilt_limit_deg: positive(
            "controller.tilt_limit_deg",
            c.tilt_limit_deg,
            DEFAULT_TILT_LIMIT_DEG,
            30.0,
        )?,
        k_pz: or_range("controller.k_pz", c.k_pz, DEFAULT_K_PZ, 0.0, 100.0)?,
        k_dz: or_range("controller.k_dz", c.k_dz, DEFAULT_K_DZ, 0.0, 100.0)?,
        k_iz: or_range("controller.k_iz", c.k_iz, DEFAULT_K_IZ, 0.0, 20.0)?,
        integral_limit_mps2: or_range(
            "controller.integral_limit_mps2",
            c.integral_limit_mps2,
            DEFAULT_INTEGRAL_LIMIT_MPS2,
            0.0,
            9.81 / 2.0,
        )?,
        k_psi: or_range("controller.k_psi", c.k_psi, DEFAULT_K_PSI, 0.0, 20.0)?,
        yaw_rate_limit_deg_s: positive(
            "controller.yaw_rate_limit_deg_s",
            c.yaw_rate_limit_deg_s,
            DEFAULT_YAW_RATE_LIMIT_DEG_S,
            360.0,
        )?,
        hover_thrust_pwm: hover,
        thrust_min_pwm: tmin,
        thrust_max_pwm: tmax,
        noise: NoiseModel {
            sigma_pos_m: or_range(
                "controller.noise.sigma_pos_m",
                noise.sigma_pos_m,
                DEFAULT_SIGMA_POS_M,
                0.0,
                1.0,
            )?,
            sigma_vel_mps: or_range(
                "controller.noise.sigma_vel_mps",
                noise.sigma_vel_mps,
                DEFAULT_SIGMA_VEL_MPS,
                0.0,
                10.0,
            )?,
            leader_bound_m: or_range(
                "controller.noise.leader_bound_m",
                noise.leader_bound_m,
                0.0,
                0.0,
                1.0,
            )?,
        },
    })
}

/// Each UAV flies at its own type's hover thrust, so each must lie strictly inside the thrust
/// clip, like `controller.hover_thrust_pwm` (the value types without one resolve to).
fn check_type_hover(robots: &[Robot], c: &ControllerConfig) -> Result<(), ConfigError> {
    let (tmin, tmax) = (c.thrust_min_pwm, c.thrust_max_pwm);
    for t in robots.iter().map(|r| &r.robot_type) {
        let hover = t.hover_thrust_pwm;
        if !(tmin < hover && hover < tmax) {
            return Err(order(
                &format!("robot_types.{}.hover_thrust_pwm", t.name),
                format!(
                    "must lie strictly between controller.thrust_min_pwm {tmin} and \
                     controller.thrust_max_pwm {tmax}, got {hover}"
                ),
            ));
        }
    }
    Ok(())
}

fn trust_section(
    t: Option<raw::RawTrust>,
    graph: &Graph,
    names: &[&str],
    rate_hz: RateHz,
) -> Result<TrustConfig, ConfigError> {
    let t = t.unwrap_or(raw::RawTrust {
        enabled: None,
        theta_m: None,
        eta_per_s: None,
        edges: None,
    });
    let theta = positive("trust.theta_m", t.theta_m, DEFAULT_THETA_M, 10.0)?;
    let rate = f64::from(rate_hz.get());
    let eta = positive("trust.eta_per_s", t.eta_per_s, DEFAULT_ETA_PER_S, rate)?;
    let n = graph.len();
    let mut theta_m = DMatrix::from_element(n, n, theta);
    for (k, e) in t.edges.unwrap_or_default().iter().enumerate() {
        let key = format!("trust.edges[{k}]");
        let i = index_of(&format!("{key}.from"), names, &e.from)?;
        let j = index_of(&format!("{key}.to"), names, &e.to)?;
        if graph.weight(i, j) <= 0.0 {
            return Err(order(
                &key,
                format!(
                    "{} does not listen to {} (a_ij = 0), so there is no trust to tune",
                    e.from, e.to
                ),
            ));
        }
        let v = positive(&format!("{key}.theta_m"), Some(e.theta_m), theta, 10.0)?;
        if let Some(slot) = theta_m.get_mut((i, j)) {
            *slot = v;
        }
    }
    Ok(TrustConfig {
        enabled: t.enabled.unwrap_or(true),
        theta_default_m: theta,
        theta_m,
        eta_per_s: eta,
    })
}

fn failsafe_section(f: Option<raw::RawFailsafe>) -> Result<FailsafeConfig, ConfigError> {
    let f = f.unwrap_or(raw::RawFailsafe {
        link_lost_action: None,
        mocap_stale_hold_ms: None,
        mocap_stale_land_ms: None,
        battery_low_v: None,
        loop_overrun_count: None,
        onboard_landing: None,
        onboard_landing_after_ms: None,
    });
    let after_ms = int_range(
        "failsafe.onboard_landing_after_ms",
        f.onboard_landing_after_ms.unwrap_or(100),
        20,
        400,
    )?;
    let hold = int_range(
        "failsafe.mocap_stale_hold_ms",
        f.mocap_stale_hold_ms.unwrap_or(DEFAULT_MOCAP_STALE_HOLD_MS),
        10,
        1000,
    )?;
    if f.mocap_stale_land_ms.is_some() {
        return Err(ConfigError::invalid(
            "failsafe.mocap_stale_land_ms",
            Problem::Unsupported {
                why: "the swarm starts landing as soon as a UAV's mocap has been stale for failsafe.mocap_stale_hold_ms (the safer side); remove the key",
            },
        ));
    }
    let overruns = int_range(
        "failsafe.loop_overrun_count",
        u64::from(f.loop_overrun_count.unwrap_or(DEFAULT_LOOP_OVERRUN_COUNT)),
        1,
        1000,
    )?;
    Ok(FailsafeConfig {
        link_lost_action: f.link_lost_action.unwrap_or(LinkLostAction::Swarm),
        mocap_stale_hold: Duration::from_millis(hold),
        battery_low_v: or_range(
            "failsafe.battery_low_v",
            f.battery_low_v,
            DEFAULT_BATTERY_LOW_V,
            2.8,
            4.2,
        )?,
        loop_overrun_count: u32::try_from(overruns).unwrap_or(DEFAULT_LOOP_OVERRUN_COUNT),
        onboard_landing: f.onboard_landing.unwrap_or(true),
        onboard_landing_after_ms: u32::try_from(after_ms).unwrap_or(100),
    })
}

/// Spare dongles: each names a declared dongle that is not itself a spare, of the same kind,
/// inline mode and (when both are declared) firmware, and at most one spare per dongle.
fn check_spares(dongles: &[DongleInfo]) -> Result<(), ConfigError> {
    for (k, d) in dongles.iter().enumerate() {
        let Some(p) = d.spare_for else { continue };
        let key = format!("radio.dongles[{k}].spare_for");
        let bad = |why: String| Err(ConfigError::invalid(key.clone(), Problem::Order(why)));
        if p == d.selector {
            return bad(format!("dongle {p} cannot be its own spare"));
        }
        let Some(primary) = dongles.iter().find(|x| x.selector == p) else {
            return bad(format!(
                "names dongle {p}, which radio.dongles does not declare"
            ));
        };
        if primary.spare_for.is_some() {
            return bad(format!("dongle {p} is itself a spare"));
        }
        if primary.kind != d.kind || primary.inline_mode != d.inline_mode {
            return bad(format!(
                "a spare must be the same kind and inline mode as dongle {p} (its links move over as they are)"
            ));
        }
        if let (Some(a), Some(b)) = (primary.firmware, d.firmware) {
            if a != b {
                return bad(format!("a spare must run the same firmware as dongle {p}"));
            }
        }
        if dongles.iter().take(k).any(|x| x.spare_for == Some(p)) {
            return bad(format!("dongle {p} already has a spare"));
        }
    }
    Ok(())
}

/// Radio nodes: every robot on one dongle is served by the same node (or none), and robots on
/// nodes need the `zenoh:` section (the central daemon listens there; each node connects).
fn nodes_check(robots: &[Robot], zenoh: Option<&ZenohConfig>) -> Result<(), ConfigError> {
    let mut by_dongle: std::collections::HashMap<String, (&str, Option<&str>)> =
        std::collections::HashMap::new();
    let mut per_lane: std::collections::HashMap<(String, String), usize> =
        std::collections::HashMap::new();
    for r in robots {
        if let Some(n) = r.node.as_deref() {
            let k = per_lane
                .entry((n.to_owned(), super::robots::node_lane_key(&r.uri)))
                .or_insert(0);
            *k += 1;
            if *k > radio::link::node_wire::MAX_LANE_LINKS {
                return Err(ConfigError::invalid(
                    format!("robots.{}.node", r.name),
                    Problem::Node(format!(
                        "more than {} robots on one lane of radio node {n}",
                        radio::link::node_wire::MAX_LANE_LINKS
                    )),
                ));
            }
        }
        let node = r.node.as_deref();
        if node.is_some() && zenoh.map_or(true, |z| z.listen.is_empty() && z.connect.is_empty()) {
            return Err(ConfigError::invalid(
                format!("robots.{}.node", r.name),
                Problem::Node(
                    "robots on a radio node need a `zenoh:` section with `listen` (the central \
                     daemon listens there; `flockd radio-node` connects to it)"
                        .to_owned(),
                ),
            ));
        }
        let radio::uri::Uri::Radio(u) = &r.uri else {
            continue;
        };
        let dongle = u.dongle.to_string();
        match by_dongle.get(&dongle) {
            Some((other, n)) if *n != node => {
                return Err(ConfigError::invalid(
                    format!("robots.{}.node", r.name),
                    Problem::Node(format!(
                        "{} and {other} share dongle {dongle} but not the node ({} vs {}): a dongle is plugged into one machine",
                        r.name,
                        node.unwrap_or("this machine"),
                        n.unwrap_or("this machine"),
                    )),
                ));
            }
            Some(_) => {}
            None => {
                by_dongle.insert(dongle, (r.name.as_str(), node));
            }
        }
    }
    Ok(())
}
