//! `config.resolved.yaml`: the typed config a run used, after defaults and validation, as YAML a
//! person reads — the input's sections and key names (units in the names), every default filled
//! in, robots by name, the graph as named edges with weights, times in seconds, enums by their
//! config words. A record of what ran, next to `config.yaml` (the text as written).

use serde_yaml::{Mapping, Value};

use crate::config::raw::word;
use crate::config::types::{Config, DisturbanceEffect, FaultEffect, MocapSource, Robot};

fn map<const N: usize>(items: [(&str, Value); N]) -> Value {
    let mut m = Mapping::new();
    for (k, v) in items {
        m.insert(Value::from(k), v);
    }
    Value::Mapping(m)
}

fn s(text: impl Into<String>) -> Value {
    Value::String(text.into())
}

fn f(x: f64) -> Value {
    Value::from(x)
}

fn secs(d: std::time::Duration) -> Value {
    // Rounded to the microsecond (no 3.0061769999999997).
    f((d.as_secs_f64() * 1e6).round() / 1e6)
}

fn v3(v: &nalgebra::Vector3<f64>) -> Value {
    Value::Sequence(vec![f(v.x), f(v.y), f(v.z)])
}

fn opt<T>(o: Option<T>, g: impl FnOnce(T) -> Value) -> Value {
    o.map_or(Value::Null, g)
}

fn robot(r: &Robot) -> Value {
    let params: Mapping = r
        .firmware_params
        .iter()
        .map(|(k, v)| (s(k.as_str()), f(*v)))
        .collect();
    let topics: Mapping = r
        .firmware_logging
        .iter()
        .map(|b| {
            let vars = b.vars.iter().map(|v| s(v.as_str())).collect();
            let t = map([("frequency", f(b.rate_hz)), ("vars", Value::Sequence(vars))]);
            (s(b.topic.as_str()), t)
        })
        .collect();
    map([
        ("uri", s(r.uri.to_string())),
        ("initial_position_m", v3(&r.initial_position_m)),
        ("offset_m", v3(&r.offset_m)),
        ("mocap_name", s(r.mocap_name.as_str())),
        (
            "robot_type",
            map([
                ("name", s(r.robot_type.name.as_str())),
                ("mass_kg", f(r.robot_type.mass_kg)),
                (
                    "hover_thrust_pwm",
                    Value::from(r.robot_type.hover_thrust_pwm),
                ),
            ]),
        ),
        ("battery_low_v", f(r.battery_low_v)),
        ("node", opt(r.node.as_deref(), s)),
        ("firmware_params", Value::Mapping(params)),
        (
            "firmware_logging",
            map([("custom_topics", Value::Mapping(topics))]),
        ),
    ])
}

fn mocap(c: &Config) -> Value {
    let m = &c.mocap;
    let mut out = match &m.source {
        MocapSource::ViconUdp {
            bind,
            allowed_sender,
            allowed_port,
        } => map([
            ("kind", s("vicon-udp")),
            ("bind", s(bind.to_string())),
            (
                "allowed_sender",
                match (allowed_sender, allowed_port) {
                    (Some(ip), Some(p)) => s(std::net::SocketAddr::new(*ip, *p).to_string()),
                    (Some(ip), None) => s(ip.to_string()),
                    (None, _) => Value::Null,
                },
            ),
            ("accept_any_sender", Value::from(allowed_sender.is_none())),
        ]),
        MocapSource::ViconDataStream { server } => map([
            ("kind", s("vicon-datastream")),
            ("server", s(server.to_string())),
        ]),
        MocapSource::Sim => map([("kind", s("sim"))]),
        MocapSource::Replay { file } => map([
            ("kind", s("replay")),
            ("replay_file", s(file.display().to_string())),
        ]),
    };
    if let Value::Mapping(o) = &mut out {
        o.insert(s("rate_hz"), Value::from(m.rate_hz));
        o.insert(s("stale_frames"), Value::from(m.stale_frames));
        o.insert(
            s("flight_volume"),
            map([
                ("min_m", v3(&m.flight_volume.min_m)),
                ("max_m", v3(&m.flight_volume.max_m)),
            ]),
        );
        o.insert(s("max_speed_mps"), f(m.max_speed_mps));
    }
    out
}

fn name_of(c: &Config, i: usize) -> Value {
    s(c.robots.get(i).map_or("?", |r| r.name.as_str()))
}

fn graph(c: &Config) -> Value {
    let a = c.graph.adjacency();
    let mut edges = Vec::new();
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            if let Some(&w) = a.get((i, j)).filter(|w| **w != 0.0) {
                // Directed: i listens to j with weight a_ij.
                edges.push(Value::Sequence(vec![name_of(c, i), name_of(c, j), f(w)]));
            }
        }
    }
    let pinning: Mapping = c
        .graph
        .pinning()
        .iter()
        .enumerate()
        .map(|(i, g)| (name_of(c, i), f(*g)))
        .collect();
    map([
        ("directed_edges", Value::Sequence(edges)),
        ("pinning", Value::Mapping(pinning)),
        ("leader_m", v3(&c.graph.leader_m())),
    ])
}

fn m2(m: &nalgebra::Matrix2<f64>) -> Value {
    Value::Sequence(
        m.row_iter()
            .map(|r| Value::Sequence(r.iter().map(|x| f(*x)).collect()))
            .collect(),
    )
}

fn controller(c: &Config) -> Value {
    let k = &c.controller;
    map([
        ("rate_hz", Value::from(k.rate_hz.get())),
        ("lambda_per_s", f(k.lambda_per_s)),
        ("q", m2(&k.q)),
        ("r", m2(&k.r)),
        ("tilt_limit_deg", f(k.tilt_limit_deg)),
        ("k_pz", f(k.k_pz)),
        ("k_dz", f(k.k_dz)),
        ("k_iz", f(k.k_iz)),
        ("k_psi", f(k.k_psi)),
        ("yaw_rate_limit_deg_s", f(k.yaw_rate_limit_deg_s)),
        ("hover_thrust_pwm", Value::from(k.hover_thrust_pwm)),
        ("thrust_min_pwm", Value::from(k.thrust_min_pwm)),
        ("thrust_max_pwm", Value::from(k.thrust_max_pwm)),
        (
            "noise",
            map([
                ("sigma_pos_m", f(k.noise.sigma_pos_m)),
                ("sigma_vel_mps", f(k.noise.sigma_vel_mps)),
                ("leader_bound_m", f(k.noise.leader_bound_m)),
            ]),
        ),
    ])
}

fn trust(c: &Config) -> Value {
    let t = &c.trust;
    // θ per edge where it differs from the default.
    let mut overrides = Vec::new();
    for i in 0..t.theta_m.nrows() {
        for j in 0..t.theta_m.ncols() {
            let linked = c.graph.adjacency().get((i, j)).is_some_and(|w| *w != 0.0);
            if let Some(&th) = t
                .theta_m
                .get((i, j))
                .filter(|th| linked && **th != t.theta_default_m)
            {
                overrides.push(Value::Sequence(vec![name_of(c, i), name_of(c, j), f(th)]));
            }
        }
    }
    map([
        ("enabled", Value::from(t.enabled)),
        ("theta_m", f(t.theta_default_m)),
        ("theta_overrides_m", Value::Sequence(overrides)),
        ("eta_per_s", f(t.eta_per_s)),
    ])
}

fn radio(c: &Config) -> Value {
    let r = &c.radio;
    let dongles = r
        .dongles
        .iter()
        .map(|d| {
            map([
                ("dongle", s(d.selector.to_string())),
                ("kind", s(d.kind.to_string())),
                ("inline_mode", Value::from(d.inline_mode)),
                ("firmware", opt(d.firmware, |fw| s(fw.to_string()))),
                ("spare_for", opt(d.spare_for.as_ref(), |x| s(x.to_string()))),
            ])
        })
        .collect();
    map([
        ("dongles", Value::Sequence(dongles)),
        ("setpoint_rate_hz", Value::from(r.setpoint_rate_hz.get())),
        ("pose_streaming", s(word(&r.pose_streaming))),
        ("pose_rate_hz", Value::from(r.pose_rate_hz.get())),
        ("broadcast_repeats", Value::from(r.broadcast_repeats)),
        ("link_lost_timeout_s", secs(r.link_lost_timeout)),
    ])
}

fn failsafe(c: &Config) -> Value {
    let x = &c.failsafe;
    map([
        ("link_lost_action", s(word(&x.link_lost_action))),
        ("mocap_stale_hold_s", secs(x.mocap_stale_hold)),
        ("battery_low_v", f(x.battery_low_v)),
        ("loop_overrun_count", Value::from(x.loop_overrun_count)),
        ("onboard_landing", Value::from(x.onboard_landing)),
        (
            "onboard_landing_after_ms",
            Value::from(x.onboard_landing_after_ms),
        ),
    ])
}

fn mission(c: &Config) -> Value {
    let m = &c.mission;
    let script = m
        .script
        .iter()
        .map(|st| map([("at_s", secs(st.at)), ("action", s(word(&st.action)))]))
        .collect();
    map([
        ("start", s(word(&m.start))),
        ("takeoff_height_m", f(m.takeoff_height_m)),
        ("takeoff_duration_s", secs(m.takeoff_duration)),
        ("hover_hold_s", secs(m.hover_hold)),
        ("land_duration_s", secs(m.land_duration)),
        ("script", Value::Sequence(script)),
    ])
}

fn fault_kind(e: &FaultEffect) -> Value {
    match e {
        FaultEffect::LinkOutage => map([("kind", s("link-outage"))]),
        FaultEffect::LinkLoss { loss } => map([("kind", s("link-loss")), ("loss", f(*loss))]),
        FaultEffect::MocapBias { offset_m } => {
            map([("kind", s("mocap-bias")), ("offset_m", v3(offset_m))])
        }
        FaultEffect::Stubborn { offset_m } => {
            map([("kind", s("stubborn")), ("offset_m", v3(offset_m))])
        }
        FaultEffect::MocapStop => map([("kind", s("mocap-stop"))]),
        FaultEffect::DongleUnplug => map([("kind", s("dongle-unplug"))]),
    }
}

fn zenoh(c: &Config) -> Value {
    let Some(z) = &c.zenoh else {
        return Value::Null;
    };
    let list = |v: &[String]| Value::Sequence(v.iter().map(|e| s(e.as_str())).collect());
    map([
        ("mode", s(crate::config::raw::word(&z.mode))),
        ("listen", list(&z.listen)),
        ("connect", list(&z.connect)),
        ("prefix", s(z.prefix.as_str())),
        ("pose_rate_hz", f(z.pose_rate_hz)),
        ("status_rate_hz", f(z.status_rate_hz)),
        ("commands", s(crate::config::raw::word(&z.commands))),
        ("multicast_scouting", Value::from(z.multicast_scouting)),
    ])
}

fn scenario(c: &Config) -> Value {
    let Some(sc) = &c.scenario else {
        return Value::Null;
    };
    let faults = sc
        .faults
        .iter()
        .map(|x| {
            let mut v = fault_kind(&x.effect);
            if let Value::Mapping(m) = &mut v {
                m.insert(s("at_s"), secs(x.at));
                m.insert(s("uav"), opt(x.uav, |i| name_of(c, i)));
                m.insert(s("duration_s"), opt(x.duration, secs));
            }
            v
        })
        .collect();
    let disturbances = sc
        .disturbances
        .iter()
        .map(|d| {
            let (kind, key, v) = match &d.effect {
                DisturbanceEffect::Push { offset_m } => ("push", "offset_m", v3(offset_m)),
                DisturbanceEffect::Pulse { force_n } => ("pulse", "force_n", v3(force_n)),
            };
            map([
                ("at_s", secs(d.at)),
                ("uav", name_of(c, d.uav)),
                ("kind", s(kind)),
                (key, v),
                ("duration_s", secs(d.duration)),
            ])
        })
        .collect();
    let noise = opt(sc.noise.as_ref(), |n| {
        map([
            ("sigma_pos_m", opt(n.sigma_pos_m, f)),
            ("bounded_m", f(n.bounded_m)),
            ("outlier_prob", f(n.outlier_prob)),
            ("outlier_m", f(n.outlier_m)),
            ("dropout_prob", f(n.dropout_prob)),
            ("frame_drop_prob", f(n.frame_drop_prob)),
            ("delay_prob", f(n.delay_prob)),
            ("delay_frames", Value::from(n.delay_frames)),
        ])
    });
    map([
        ("seed", opt(sc.seed, Value::from)),
        ("firmware", s(sc.firmware.release_tag())),
        ("mocap_rate_hz", Value::from(sc.mocap_rate_hz)),
        ("duration_s", opt(sc.duration, secs)),
        ("noise", noise),
        ("faults", Value::Sequence(faults)),
        ("disturbances", Value::Sequence(disturbances)),
    ])
}

/// The resolved config as YAML text.
pub fn to_yaml(c: &Config) -> String {
    let robots: Mapping = c
        .robots
        .iter()
        .map(|r| (s(r.name.as_str()), robot(r)))
        .collect();
    let doc = map([
        ("robots", Value::Mapping(robots)),
        (
            "disabled_robots",
            Value::Sequence(c.disabled_robots.iter().map(|n| s(n.as_str())).collect()),
        ),
        ("radio", radio(c)),
        ("mocap", mocap(c)),
        ("graph", graph(c)),
        ("controller", controller(c)),
        ("trust", trust(c)),
        ("failsafe", failsafe(c)),
        ("mission", mission(c)),
        (
            "recording",
            map([
                ("enabled", Value::from(c.recording.enabled)),
                ("out_dir", s(c.recording.out_dir.display().to_string())),
                ("mcap", Value::from(c.recording.mcap)),
            ]),
        ),
        ("scenario", scenario(c)),
        ("zenoh", zenoh(c)),
    ]);
    let mut body = String::new();
    emit(&mut body, &doc, 0);
    format!(
        "# The config this run used after defaults and validation (flockd {}); config.yaml is the\n\
         # text as written. Edges are directed: [i, j, a_ij] = i listens to j with weight a_ij.\n{body}",
        env!("CARGO_PKG_VERSION")
    )
}

/// One scalar as YAML (quoted where YAML needs it).
fn scalar(v: &Value) -> String {
    match v {
        Value::Null => "null".to_owned(),
        other => serde_yaml::to_string(other)
            .map(|t| t.trim_end().to_owned())
            .unwrap_or_else(|_| "null".to_owned()),
    }
}

fn is_flat(v: &Value) -> bool {
    match v {
        Value::Sequence(items) => items
            .iter()
            .all(|i| !matches!(i, Value::Sequence(_) | Value::Mapping(_))),
        Value::Mapping(_) => false,
        _ => true,
    }
}

/// A value written inline: a scalar, or a sequence of scalars in flow style `[a, b]`.
fn inline(v: &Value) -> String {
    match v {
        Value::Sequence(items) => {
            let parts: Vec<String> = items.iter().map(scalar).collect();
            format!("[{}]", parts.join(", "))
        }
        other => scalar(other),
    }
}

/// Block YAML with flow-style scalar sequences (`offset_m: [0.5, 0.5, 0.0]`, edges as
/// `- [cf1, cf2, 1.0]`), two spaces per level.
fn emit(out: &mut String, v: &Value, indent: usize) {
    let pad = " ".repeat(indent);
    match v {
        Value::Mapping(m) => {
            if m.is_empty() {
                out.push_str(&pad);
                out.push_str("{}\n");
            }
            for (k, val) in m {
                let key = scalar(k);
                if is_flat(val) {
                    out.push_str(&format!("{pad}{key}: {}\n", inline(val)));
                } else if matches!(val, Value::Mapping(x) if x.is_empty()) {
                    out.push_str(&format!("{pad}{key}: {{}}\n"));
                } else {
                    out.push_str(&format!("{pad}{key}:\n"));
                    emit(out, val, indent + 2);
                }
            }
        }
        Value::Sequence(items) => {
            for item in items {
                if is_flat(item) {
                    out.push_str(&format!("{pad}- {}\n", inline(item)));
                } else {
                    // A mapping item: its first line after the dash, the rest aligned.
                    let mut sub = String::new();
                    emit(&mut sub, item, indent + 2);
                    let trimmed = sub.get(indent + 2..).unwrap_or("");
                    out.push_str(&format!("{pad}- {trimmed}"));
                }
            }
        }
        other => {
            out.push_str(&pad);
            out.push_str(&inline(other));
            out.push('\n');
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_resolved_config_is_yaml_with_every_section() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        for name in ["sim.yaml", "experiment-3.yaml", "lab.yaml", "world.yaml"] {
            let c = crate::config::Config::load(dir.join(name)).unwrap();
            let text = super::to_yaml(&c);
            let v: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
            for key in [
                "robots",
                "radio",
                "mocap",
                "graph",
                "controller",
                "trust",
                "failsafe",
                "mission",
                "recording",
            ] {
                assert!(v.get(key).is_some(), "{name}: no {key} in\n{text}");
            }
            let cf1 = &v["robots"]["cf1"]["offset_m"];
            assert_eq!(cf1.as_sequence().map(Vec::len), Some(3), "{name}");
            assert!(
                !text.contains("[231"),
                "{name}: debug formatting in\n{text}"
            );
        }
    }
}
