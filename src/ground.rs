//! The config side of the pipeline: turns a validated [`Config`] into the pure core's
//! [`Stages`] (graph, controller, trust, holds, per-UAV thrust, mission timing and script, per-UAV
//! specs) and
//! the pose-quality settings for its mocap section. Everything after this works on typed core
//! values; the pipeline itself lives in `flockd_core::pipeline` (re-exported here).

use flocktime::Duration;
use nalgebra::{DMatrix, Vector2};

pub use flockd_core::pipeline::*;

use crate::config::{Config, MissionAction};
use crate::control::tick::TickConfig;
use crate::control::{
    AttitudeConvention, ControllerParams, GraphSpec, HoldParams, Leader, TrustParams, UavThrust,
};
use crate::mission::{MissionParams, MissionScript, OperatorCommand, ScriptEntry, Task};

/// Build the control stages from a validated config.
pub fn stages(c: &Config) -> Result<Stages, GroundError> {
    let n = c.graph.len();
    let adjacency: DMatrix<f64> = c.graph.adjacency().clone();
    let pinning: Vec<f64> = (0..n).map(|i| c.graph.pin(i)).collect();
    let offsets: Vec<Vector2<f64>> = c
        .robots
        .iter()
        .map(|r| Vector2::new(r.offset_m.x, r.offset_m.y))
        .collect();
    let leader3 = c.graph.leader_m();
    let leader_xy = Vector2::new(leader3.x, leader3.y);
    let graph = GraphSpec::from_adjacency(&adjacency, pinning, offsets, leader_xy)?;
    let period_s = c.controller.rate_hz.period().as_secs_f64();
    let controller = ControllerParams::from_riccati(
        c.controller.lambda_per_s,
        &c.controller.q,
        &c.controller.r,
        c.controller.tilt_limit_deg,
        AttitudeConvention::Crazyflie,
        period_s,
    )?;
    let mut theta_overrides = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let th = c
                .trust
                .theta_m
                .get((i, j))
                .copied()
                .unwrap_or(c.trust.theta_default_m);
            if c.graph.weight(i, j) > 0.0 && th != c.trust.theta_default_m {
                theta_overrides.push((i, j, th));
            }
        }
    }
    let trust = TrustParams {
        enabled: c.trust.enabled,
        eta_per_s: c.trust.eta_per_s,
        theta_m: c.trust.theta_default_m,
        theta_overrides,
        ..TrustParams::default()
    };
    let takeoff_s = c.mission.takeoff_duration.as_secs_f64();
    // Swarm-wide fallback: controller.hover_thrust_pwm. Each robot's type already resolves to it
    // when the type gives no hover thrust (config::robots), so every UAV gets its own below.
    let swarm_thrust = UavThrust::from_hover(f64::from(c.controller.hover_thrust_pwm));
    // Each UAV hovers at its own type's thrust and descends open-loop at 85 % of it (about
    // 1.5 m/s² downward at first, so it never climbs whatever the airframe).
    let uav_thrust: Vec<UavThrust> = c
        .robots
        .iter()
        .map(|r| UavThrust::from_hover(f64::from(r.robot_type.hover_thrust_pwm)))
        .collect();
    let hold = HoldParams {
        kp_z: c.controller.k_pz,
        kd_z: c.controller.k_dz,
        ki_z: c.controller.k_iz,
        i_limit_mps2: c.controller.integral_limit_mps2,
        hover_pwm: swarm_thrust.hover_pwm,
        min_pwm: f64::from(c.controller.thrust_min_pwm),
        max_pwm: f64::from(c.controller.thrust_max_pwm),
        kp_yaw: c.controller.k_psi,
        max_yaw_rate_dps: c.controller.yaw_rate_limit_deg_s,
        altitude_m: c.mission.takeoff_height_m,
        takeoff_ramp_start_s: 0.0,
        takeoff_ramp_end_s: takeoff_s,
        landing_ramp_s: c.mission.land_duration.as_secs_f64(),
        descent_pwm: swarm_thrust.descent_pwm,
        ..HoldParams::default()
    };
    let mission = MissionParams {
        takeoff_duration: c.mission.takeoff_duration + Duration::from_millis(500),
        // The ramp, then settling onto the floor; a landing ends earlier once every UAV rests
        // (Event::Landed). At the timeout the motors stop wherever the UAVs are.
        landing_duration: c.mission.land_duration + Duration::from_secs(2),
        // The control core counts missed deadlines (`failsafe.loop_overrun_count` in a row) and
        // raises one LoopOverrun when they reach the limit: the mission lands on that one.
        overrun_limit: 1,
        ..MissionParams::default()
    }
    .validate()?;
    let tick = TickConfig {
        controller,
        hold,
        uav_thrust,
        trust,
        mission,
        hold_timeout: c.failsafe.mocap_stale_hold,
    };
    let entries = c
        .mission
        .script
        .iter()
        .map(|s| ScriptEntry {
            at_s: s.at.as_secs_f64(),
            command: match s.action {
                MissionAction::Takeoff => OperatorCommand::TakeOff,
                MissionAction::Hold => OperatorCommand::SwitchTask(Task::Waypoint),
                MissionAction::Consensus => OperatorCommand::SwitchTask(Task::Consensus),
                MissionAction::Land => OperatorCommand::Land,
            },
        })
        .collect();
    Ok(Stages {
        graph,
        tick,
        script: MissionScript::new(entries)?,
        leader: Leader {
            pos_m: leader_xy,
            vel_mps: Vector2::zeros(),
            acc_mps2: Vector2::zeros(),
        },
        uavs: c
            .robots
            .iter()
            .map(|r| UavSpec {
                name: r.name.clone(),
                mocap_name: r.mocap_name.clone(),
                battery_low_v: r.battery_low_v,
            })
            .collect(),
    })
}

/// The pose-quality settings for a config's mocap section, for a stream at `frame_period`.
/// Bit-identical repeated poses are *not* a fault (a body at rest, a filtered or test-sent stream
/// repeats exactly): no frozen-tracker rule. What is a fault: no new frame for
/// `mocap.stale_frames` periods (stale), frame numbers that repeat or go back (duplicates,
/// out of order: dropped), a jump faster than `mocap.max_speed_mps` or a pose outside
/// `mocap.flight_volume` (rejected), an occluded body.
pub fn quality_config(c: &Config, frame_period: Duration) -> vicon::QualityConfig {
    let v = &c.mocap.flight_volume;
    let defaults = vicon::QualityConfig::default();
    vicon::QualityConfig {
        stale_after_frames: c.mocap.stale_frames,
        frame_period,
        max_speed_mps: c.mocap.max_speed_mps,
        volume: Some(vicon::quality::Volume {
            min_m: [v.min_m.x, v.min_m.y, v.min_m.z],
            max_m: [v.max_m.x, v.max_m.y, v.max_m.z],
        }),
        frozen_after_repeats: None,
        ..defaults
    }
}

/// The pipeline for `c` with pose-quality settings `quality`, its clock started at `now`.
pub fn ground_station(
    c: &Config,
    quality: vicon::QualityConfig,
    now: flocktime::Instant,
) -> Result<GroundStation, GroundError> {
    GroundStation::new(stages(c)?, quality, now)
}
