//! `flockd check`: the human-readable report of what a validated [`Config`] means: robots, the
//! graph with the spectrum of L + G, gains, radio, mocap, failsafes, mission and scenario.
//! Loading and validation are `config`'s job; this module only formats.

use std::fmt::Write as _;

use nalgebra::{Complex, Matrix2, Vector3};

use crate::config::{Config, DisturbanceEffect, LinkLostAction, MissionAction, MocapSource};

fn v3(v: &Vector3<f64>) -> String {
    format!("({:.3}, {:.3}, {:.3})", v.x, v.y, v.z)
}

fn m2(m: &Matrix2<f64>) -> String {
    format!("[[{}, {}], [{}, {}]]", m.m11, m.m12, m.m21, m.m22)
}

/// An eigenvalue as `a` or `a ± bi`, 4 decimals.
pub fn format_eigenvalue(z: &Complex<f64>) -> String {
    if z.im.abs() < 1e-9 {
        format!("{:.4}", z.re)
    } else if z.im > 0.0 {
        format!("{:.4}+{:.4}i", z.re, z.im)
    } else {
        format!("{:.4}-{:.4}i", z.re, -z.im)
    }
}

fn action(a: MissionAction) -> String {
    crate::config::raw::word(&a)
}

/// The full report, one section per config part. `source` is shown in the header.
pub fn report(config: &Config, source: &str) -> String {
    let mut out = String::new();
    // Writing into a String cannot fail.
    let _ = write_report(&mut out, config, source);
    out
}

fn write_report(o: &mut String, c: &Config, source: &str) -> std::fmt::Result {
    writeln!(o, "config {source}: OK")?;
    writeln!(o)?;
    robots(o, c)?;
    graph(o, c)?;
    controller(o, c)?;
    writeln!(o)?;
    stability(o, c)?;
    trust(o, c)?;
    radio(o, c)?;
    mocap(o, c)?;
    zenoh(o, c)?;
    failsafe(o, c)?;
    mission(o, c)?;
    scenario(o, c)?;
    Ok(())
}

fn robots(o: &mut String, c: &Config) -> std::fmt::Result {
    writeln!(
        o,
        "robots: {} enabled{}",
        c.robots.len(),
        if c.disabled_robots.is_empty() {
            String::new()
        } else {
            format!(
                ", {} disabled ({})",
                c.disabled_robots.len(),
                c.disabled_robots.join(", ")
            )
        }
    )?;
    let w = c
        .robots
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let wu = c
        .robots
        .iter()
        .map(|r| r.uri.to_string().len())
        .max()
        .unwrap_or(3)
        .max(3);
    writeln!(
        o,
        "  {:>2}  {:<w$}  {:<wu$}  {:<24}  {:<24}  {:<10}  type",
        "i", "name", "uri", "initial_position_m", "offset_m", "mocap"
    )?;
    for (i, r) in c.robots.iter().enumerate() {
        writeln!(
            o,
            "  {:>2}  {:<w$}  {:<wu$}  {:<24}  {:<24}  {:<10}  {} ({} kg, hover {} pwm, battery low {} V)",
            i + 1,
            r.name,
            r.uri.to_string(),
            v3(&r.initial_position_m),
            v3(&r.offset_m),
            r.mocap_name,
            r.robot_type.name,
            r.robot_type.mass_kg,
            r.robot_type.hover_thrust_pwm,
            r.battery_low_v
        )?;
    }
    // What flockd writes to each Crazyflie at connect (imported, configured and its own).
    for r in &c.robots {
        if r.firmware_params.is_empty() {
            continue;
        }
        let p: Vec<String> = r
            .firmware_params
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        writeln!(o, "  sets on {} at connect: {}", r.name, p.join(", "))?;
    }
    // The log blocks each Crazyflie is asked for (names checked against its TOC at connect).
    for r in &c.robots {
        if r.firmware_logging.is_empty() {
            continue;
        }
        let t: Vec<String> = r
            .firmware_logging
            .iter()
            .map(|b| format!("{} at {} Hz ({})", b.topic, b.rate_hz, b.vars.join(", ")))
            .collect();
        writeln!(
            o,
            "  logs from {} (firmware_logging, {:.0} log packets/s with flockd's telemetry): {}",
            r.name,
            crate::config::fwlog::downlink_rate_hz(&r.firmware_logging),
            t.join("; ")
        )?;
    }
    // Robots served by radio nodes (`flockd radio-node CONFIG --node NAME` on their machine).
    for g in &crate::runtime::nodes::RemotePlan::of(c).groups {
        let names: Vec<&str> = g
            .uavs
            .iter()
            .filter_map(|&i| c.robots.get(i).map(|r| r.name.as_str()))
            .collect();
        writeln!(
            o,
            "  radio node {} serves {} on its lane {}: {} (run `flockd radio-node CONFIG --node {}` there)",
            g.node,
            names.len(),
            g.lane,
            names.join(", "),
            g.node
        )?;
    }
    writeln!(o)
}

fn graph(o: &mut String, c: &Config) -> std::fmt::Result {
    let g = &c.graph;
    let w = c
        .robots
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(4)
        .max(6);
    writeln!(o, "graph: adjacency a_ij (row i listens to column j)")?;
    write!(o, "  {:<w$}", "")?;
    for r in &c.robots {
        write!(o, " {:>w$}", r.name)?;
    }
    writeln!(o, " | {:>w$}", "g_i")?;
    for (i, r) in c.robots.iter().enumerate() {
        write!(o, "  {:<w$}", r.name)?;
        for j in 0..g.len() {
            write!(o, " {:>w$}", g.weight(i, j))?;
        }
        writeln!(o, " | {:>w$}", g.pin(i))?;
    }
    writeln!(o, "  leader x_0: {} m", v3(&g.leader_m()))?;
    let eig: Vec<String> = g.eigenvalues().iter().map(format_eigenvalue).collect();
    writeln!(
        o,
        "  eig(L+G): {{{}}}{}",
        eig.join(", "),
        if g.is_symmetric() {
            " (symmetric graph: real)"
        } else {
            ""
        }
    )?;
    writeln!(o)
}

fn controller(o: &mut String, c: &Config) -> std::fmt::Result {
    let k = &c.controller;
    writeln!(
        o,
        "controller: {} Hz (period {} us)",
        k.rate_hz.get(),
        k.rate_hz.period().as_micros()
    )?;
    writeln!(
        o,
        "  lambda = {} 1/s, Q = {}, R = {} (K = R^-1 P from the Riccati equation)",
        k.lambda_per_s,
        m2(&k.q),
        m2(&k.r)
    )?;
    writeln!(o, "  tilt limit {} deg; altitude k_pz {} k_dz {} k_iz {} (integral clamp {} m/s^2); yaw k_psi {} (max {} deg/s)",
        k.tilt_limit_deg, k.k_pz, k.k_dz, k.k_iz, k.integral_limit_mps2, k.k_psi, k.yaw_rate_limit_deg_s)?;
    writeln!(
        o,
        "  thrust pwm: min {} / hover {} / max {}",
        k.thrust_min_pwm, k.hover_thrust_pwm, k.thrust_max_pwm
    )?;
    let b = k.noise.bounds(c.robots.len());
    writeln!(
        o,
        "  noise: sigma_pos {} m, sigma_vel {} m/s -> mu1_B {:.4} m, mu2_B {:.4} m/s, mu0_B {} m",
        k.noise.sigma_pos_m, k.noise.sigma_vel_mps, b.mu1_m, b.mu2_mps, b.mu0_m
    )
}

fn bound_line(
    o: &mut String,
    label: &str,
    b: &Result<crate::control::BoundReport, crate::control::BoundError>,
    volume_diag_m: f64,
) -> std::fmt::Result {
    match b {
        Ok(b) => writeln!(
            o,
            "  bound (58), {label}: c0 {:.4}, c1 {:.4}, c2 {:.4}, c3 {:.4} -> rho {:.4}; ultimate |r| <= {:.4}, |e| <= {:.4} m, slot error <= {:.4} m{}",
            b.c0,
            b.c1,
            b.c2,
            b.c3,
            b.rho,
            b.r_ult,
            b.e_ult_m,
            b.delta_ult_m,
            if b.delta_ult_m > volume_diag_m {
                format!(
                    " (uninformative: larger than the flight volume's {volume_diag_m:.2} m diagonal)"
                )
            } else {
                String::new()
            }
        ),
        Err(e) => writeln!(o, "  bound (58), {label}: not computed ({e})"),
    }
}

fn stability(o: &mut String, c: &Config) -> std::fmt::Result {
    match crate::config::analysis::stability(c) {
        Err(e) => writeln!(o, "stability: not computed ({e})")?,
        Ok(s) => {
            let q: Vec<String> = s.lemma1.q.iter().map(|v| format!("{v:.4}")).collect();
            let w: Vec<String> = s
                .lemma1
                .w
                .diagonal()
                .iter()
                .map(|v| format!("{v:.4}"))
                .collect();
            writeln!(
                o,
                "stability: Lemma 1 holds: q = M^-1 1 = ({}), W = diag({}), lambda_min(W M + M^T W) = {:.4} > 0",
                q.join(", "),
                w.join(", "),
                s.lemma1.min_eigenvalue
            )?;
            writeln!(
                o,
                "  Riccati (49): P = {}, K = R^-1 P = {}",
                m2(&s.p),
                m2(&s.k)
            )?;
            let v = &c.mocap.flight_volume;
            let diag = (v.max_m - v.min_m).norm();
            bound_line(o, "P = W (x) P", &s.bound_lemma1, diag)?;
            bound_line(o, "P from the Lyapunov equation", &s.bound_lyapunov, diag)?;
        }
    }
    writeln!(o)
}

fn trust(o: &mut String, c: &Config) -> std::fmt::Result {
    let t = &c.trust;
    let n = c.graph.len();
    let mut overrides = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let th = t.theta_m.get((i, j)).copied().unwrap_or(t.theta_default_m);
            if c.graph.weight(i, j) > 0.0 && th != t.theta_default_m {
                let name = |k: usize| c.robots.get(k).map(|r| r.name.as_str()).unwrap_or("?");
                overrides.push(format!("{}->{} {} m", name(i), name(j), th));
            }
        }
    }
    writeln!(
        o,
        "trust: {}, theta {} m{}, eta {} 1/s",
        if t.enabled { "on" } else { "off" },
        t.theta_default_m,
        if overrides.is_empty() {
            String::new()
        } else {
            format!(" (overrides: {})", overrides.join(", "))
        },
        t.eta_per_s
    )
}

fn radio(o: &mut String, c: &Config) -> std::fmt::Result {
    let r = &c.radio;
    writeln!(
        o,
        "radio: setpoints {} Hz, poses {} Hz {}, broadcast repeats {}, link lost after {} ms",
        r.setpoint_rate_hz.get(),
        r.pose_rate_hz.get(),
        crate::config::raw::word(&r.pose_streaming),
        r.broadcast_repeats,
        r.link_lost_timeout.as_millis()
    )?;
    for d in &r.dongles {
        writeln!(
            o,
            "  dongle {}: {}{}, firmware {}",
            d.selector,
            d.kind,
            if d.inline_mode { ", inline mode" } else { "" },
            match d.firmware {
                Some(f) => f.to_string(),
                None => format!("not declared ({} assumed)", d.firmware_or_assumed()),
            }
        )?;
    }
    for d in crate::config::analysis::radio_budget(r, &c.robots, c.controller.rate_hz.get()) {
        let firmware = if d.assumed {
            String::new()
        } else if d.firmware_assumed {
            format!(
                ", firmware {} assumed (not declared in radio.dongles[].firmware)",
                d.firmware
            )
        } else {
            format!(", firmware {}", d.firmware)
        };
        writeln!(
            o,
            "  budget, dongle {} ({}{}{firmware}, {}): {}",
            d.selector,
            d.protocol,
            if d.assumed {
                ": kind not declared in radio.dongles, the slowest is assumed; `run` re-checks with the real dongle"
            } else {
                ""
            },
            d.robots.join(", "),
            d.report.message
        )?;
    }
    Ok(())
}

fn mocap(o: &mut String, c: &Config) -> std::fmt::Result {
    let m = &c.mocap;
    let source = match &m.source {
        MocapSource::ViconUdp {
            bind,
            allowed_sender,
            allowed_port,
        } => match (allowed_sender, allowed_port) {
            (Some(a), Some(p)) => {
                format!("vicon-udp on {bind}, accepting datagrams from {a}:{p} only")
            }
            (Some(a), None) => {
                format!("vicon-udp on {bind}, accepting datagrams from {a} (any port) only")
            }
            _ => format!(
                "vicon-udp on {bind}, accepting datagrams from ANY sender \
                 (mocap.accept_any_sender: true) -- WARNING: any process that can reach this \
                 port steers the UAVs"
            ),
        },
        MocapSource::ViconDataStream { server } => format!("vicon-datastream from {server}"),
        MocapSource::Sim => "sim".to_owned(),
        MocapSource::Replay { file } => format!("replay of {}", file.display()),
    };
    writeln!(
        o,
        "mocap: {source}; expected at {} Hz; stale after {} frames; volume {}..{} m; outlier gate {} m/s",
        m.rate_hz,
        m.stale_frames,
        v3(&m.flight_volume.min_m),
        v3(&m.flight_volume.max_m),
        m.max_speed_mps
    )
}

fn zenoh(o: &mut String, c: &Config) -> std::fmt::Result {
    let Some(z) = &c.zenoh else { return Ok(()) };
    let reach = if z.opens_nothing() {
        "no endpoint: no port opened, nothing can reach it".to_owned()
    } else {
        format!(
            "listen {:?}, connect {:?}, multicast scouting {}",
            z.listen,
            z.connect,
            if z.multicast_scouting { "on" } else { "off" }
        )
    };
    writeln!(
        o,
        "zenoh: {} ({reach}); publishes {} at {} Hz, {} and {} at {} Hz; commands: {} ({}){}",
        crate::config::raw::word(&z.mode),
        z.key("<uav>/pose"),
        z.pose_rate_hz,
        z.key("<uav>/status"),
        z.key("all/status"),
        z.status_rate_hz,
        crate::config::raw::word(&z.commands),
        match z.commands {
            crate::config::zenoh::ZenohCommands::None => "queries: all/status only",
            crate::config::zenoh::ZenohCommands::Safety =>
                "all/land, all/emergency_land, all/kill, <uav>/land",
            crate::config::zenoh::ZenohCommands::All => "every command query, take-off included",
        },
        if cfg!(feature = "zenoh") {
            ""
        } else {
            "; this flockd was built without Zenoh: `cargo install --path . --features zenoh`"
        }
    )
}

fn failsafe(o: &mut String, c: &Config) -> std::fmt::Result {
    let f = &c.failsafe;
    writeln!(
        o,
        "failsafe: link lost -> land {}; mocap stale -> hold up to {} ms, then land; battery low {} V; {} overruns -> land",
        match f.link_lost_action {
            LinkLostAction::Swarm => "swarm",
            LinkLostAction::Uav => "that uav",
        },
        f.mocap_stale_hold.as_millis(),
        f.battery_low_v,
        f.loop_overrun_count
    )
}

fn mission(o: &mut String, c: &Config) -> std::fmt::Result {
    let m = &c.mission;
    let steps: Vec<String> = m
        .script
        .iter()
        .map(|s| format!("{} s {}", s.at.as_secs_f64(), action(s.action)))
        .collect();
    writeln!(
        o,
        "mission: take off to {} m over {} s, land over {} s; script: {}",
        m.takeoff_height_m,
        m.takeoff_duration.as_secs_f64(),
        m.land_duration.as_secs_f64(),
        steps.join(", ")
    )?;
    writeln!(
        o,
        "recording: {} (out dir {})",
        if c.recording.enabled { "on" } else { "off" },
        c.recording.out_dir.display()
    )
}

fn scenario(o: &mut String, c: &Config) -> std::fmt::Result {
    let Some(s) = &c.scenario else {
        return Ok(());
    };
    write!(o, "scenario:")?;
    if let Some(seed) = s.seed {
        write!(o, " seed {seed}")?;
    }
    if let Some(d) = s.duration {
        write!(o, ", {} s", d.as_secs_f64())?;
    }
    if let Some(n) = &s.noise {
        write!(o, ", noise sigma_pos {} m", n.sigma_pos_m.unwrap_or(0.0))?;
    }
    writeln!(o)?;
    for d in &s.disturbances {
        let name = c.robots.get(d.uav).map(|r| r.name.as_str()).unwrap_or("?");
        let what = match d.effect {
            DisturbanceEffect::Push { offset_m } => format!("push {} m", v3(&offset_m)),
            DisturbanceEffect::Pulse { force_n } => format!("pulse {} N", v3(&force_n)),
        };
        writeln!(
            o,
            "  at {} s: {what} on {name} for {} s",
            d.at.as_secs_f64(),
            d.duration.as_secs_f64()
        )?;
    }
    Ok(())
}
