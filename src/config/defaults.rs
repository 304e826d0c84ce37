//! The defaults applied to keys a config leaves out, in one place (units in the names). `validate`
//! and the section validators (`mission`, `robots`) use them; robot-level defaults that only
//! `robots` needs (`DEFAULT_MASS_KG`, `MIN_SLOT_SEPARATION_M`) stay there. Re-exported as
//! `flockd::config::DEFAULT_*`.

/// Control loop rate, Hz.
pub const DEFAULT_CONTROL_RATE_HZ: u32 = 200;
/// Setpoints per second per UAV.
pub const DEFAULT_SETPOINT_RATE_HZ: u32 = 100;
/// Pose updates per second per UAV.
pub const DEFAULT_POSE_RATE_HZ: u32 = 100;
/// Broadcast repeats.
pub const DEFAULT_BROADCAST_REPEATS: u8 = 2;
/// Link lost after this long without an ack, ms.
pub const DEFAULT_LINK_LOST_TIMEOUT_MS: u64 = 250;
/// Vicon Tracker UDP object stream port.
pub const DEFAULT_VICON_UDP_PORT: u16 = 51001;
/// Vicon DataStream port.
pub const DEFAULT_DATASTREAM_PORT: u16 = 801;
/// Frames a body may be missing before it is invalid.
pub const DEFAULT_STALE_FRAMES: u32 = 3;
/// Expected mocap frame rate, Hz (`mocap.rate_hz`; the ground station's 200 Hz loop).
pub const DEFAULT_MOCAP_RATE_HZ: u32 = 200;
/// Outlier gate speed, m/s.
pub const DEFAULT_MAX_SPEED_MPS: f64 = 3.0;
/// Default flight volume corners, m.
pub const DEFAULT_VOLUME_MIN_M: [f64; 3] = [-1.5, -1.5, 0.0];
/// Default flight volume corners, m.
pub const DEFAULT_VOLUME_MAX_M: [f64; 3] = [1.5, 1.5, 2.0];
/// Default gains (controller-math §7, §9).
pub const DEFAULT_LAMBDA_PER_S: f64 = 1.0;
/// Riccati Q = 0.16·I (controller-math §9).
pub const DEFAULT_Q_DIAG: f64 = 0.16;
/// Riccati R = I.
pub const DEFAULT_R_DIAG: f64 = 1.0;
/// Tilt clip, deg.
pub const DEFAULT_TILT_LIMIT_DEG: f64 = 20.0;
/// Altitude gains ω = 2.5 rad/s, ζ = 1.
pub const DEFAULT_K_PZ: f64 = 6.25;
/// Altitude D gain.
pub const DEFAULT_K_DZ: f64 = 5.0;
/// Altitude I gain.
pub const DEFAULT_K_IZ: f64 = 1.0;
/// Integral clamp, m/s².
pub const DEFAULT_INTEGRAL_LIMIT_MPS2: f64 = 2.0;
/// Yaw P gain.
pub const DEFAULT_K_PSI: f64 = 2.0;
/// Yaw-rate clip, deg/s.
pub const DEFAULT_YAW_RATE_LIMIT_DEG_S: f64 = 90.0;
/// Hover thrust, PWM.
pub const DEFAULT_HOVER_THRUST_PWM: u16 = 40_000;
/// Thrust clip, PWM.
pub const DEFAULT_THRUST_MIN_PWM: u16 = 10_000;
/// Thrust clip, PWM.
pub const DEFAULT_THRUST_MAX_PWM: u16 = 60_000;
/// Noise assumption σ_pos, m.
pub const DEFAULT_SIGMA_POS_M: f64 = 0.005;
/// Noise assumption σ_vel, m/s.
pub const DEFAULT_SIGMA_VEL_MPS: f64 = 0.02;
/// Trust θ, m.
pub const DEFAULT_THETA_M: f64 = 0.1;
/// Trust η, 1/s.
pub const DEFAULT_ETA_PER_S: f64 = 2.0;
/// Hold after mocap stale this long, ms.
pub const DEFAULT_MOCAP_STALE_HOLD_MS: u64 = 100;
/// Battery threshold, V.
pub const DEFAULT_BATTERY_LOW_V: f64 = 3.3;
/// Missed deadlines before landing.
pub const DEFAULT_LOOP_OVERRUN_COUNT: u32 = 10;
/// Take-off ramp, s.
pub const DEFAULT_TAKEOFF_DURATION_S: f64 = 3.0;
/// Hover hold before consensus, s.
pub const DEFAULT_HOVER_HOLD_S: f64 = 2.0;
/// Landing ramp, s.
pub const DEFAULT_LAND_DURATION_S: f64 = 3.0;
/// Run folder parent.
pub const DEFAULT_OUT_DIR: &str = "runs";
