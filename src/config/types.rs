//! The validated, typed `Config` and its parts. Everything here has been checked once at load
//! (ranges, cross-references, the paper's Assumptions 1–2), so later code uses it without
//! re-checking and never reads a string key again. Units are in field names; times are
//! `Duration`s; the frame is the mocap world frame (x forward, y left, z up, metres).

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::time::Duration;

use nalgebra::{Matrix2, Vector3};
use radio::uri::{DongleSelector, Uri};

pub use super::dongle::{DongleFirmware, DongleInfo};
pub use super::graph::Graph;
pub use super::raw::{
    DisturbanceKind, DongleKind, LinkLostAction, MissionAction, MissionStart, MocapKind,
    PoseStreaming,
};

/// A rate in Hz, 1..=1000, that divides 1 kHz (so its period is a whole number of µs·1000/rate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct RateHz(pub(crate) u32);

impl RateHz {
    /// The rate in Hz.
    pub fn get(self) -> u32 {
        self.0
    }

    /// One period.
    pub fn period(self) -> Duration {
        Duration::from_micros(1_000_000 / u64::from(self.0.max(1)))
    }
}

/// The fully validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// Directory relative paths were resolved against (the config file's directory).
    pub base_dir: PathBuf,
    /// Enabled robots, in graph order: index i here is agent i (row i of the adjacency).
    pub robots: Vec<Robot>,
    /// Names of robots listed but disabled (not in the graph).
    pub disabled_robots: Vec<String>,
    /// Radio options.
    pub radio: RadioConfig,
    /// Motion-capture source and gates.
    pub mocap: MocapConfig,
    /// Interaction graph, pinning gains and leader reference.
    pub graph: Graph,
    /// Consensus and hold-loop gains.
    pub controller: ControllerConfig,
    /// Trust-based edge weighting.
    pub trust: TrustConfig,
    /// Failsafe thresholds.
    pub failsafe: FailsafeConfig,
    /// Mission timings and script.
    pub mission: MissionConfig,
    /// Run recording.
    pub recording: RecordingConfig,
    /// Simulator scenario, if the file has one.
    pub scenario: Option<ScenarioConfig>,
    /// Zenoh topics and command queries, if configured.
    pub zenoh: Option<ZenohConfig>,
}

/// The `zenoh:` section, resolved (`super::zenoh`).
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohConfig {
    /// Peer or client.
    pub mode: super::raw::ZenohMode,
    /// TCP endpoints it listens on (none: no port opened).
    pub listen: Vec<String>,
    /// TCP endpoints it connects to.
    pub connect: Vec<String>,
    /// Key prefix without slashes at the ends ("" = none).
    pub prefix: String,
    /// `<uav>/pose` publications per second.
    pub pose_rate_hz: f64,
    /// `<uav>/status` and `all/status` publications per second.
    pub status_rate_hz: f64,
    /// Which command queries are accepted.
    pub commands: super::raw::ZenohCommands,
    /// Zenoh's UDP multicast scouting on.
    pub multicast_scouting: bool,
}

/// One enabled robot.
#[derive(Debug, Clone)]
pub struct Robot {
    /// Unique name.
    pub name: String,
    /// Link URI (`radio://` with a unique address per channel, `udp://` or `usb://`).
    pub uri: Uri,
    /// Where it stands before take-off, m.
    pub initial_position_m: Vector3<f64>,
    /// Formation offset Δ_i from the leader reference, m.
    pub offset_m: Vector3<f64>,
    /// Object name in the mocap stream.
    pub mocap_name: String,
    /// Resolved robot type.
    pub robot_type: RobotType,
    /// Land when the battery drops below this, V.
    pub battery_low_v: f64,
    /// Crazyflie parameters set at connect (`group.name`, value): the top-level
    /// `firmware_params` overridden by the robot's own, in first-seen order.
    pub firmware_params: Vec<(String, f64)>,
    /// Log blocks it streams (`firmware_logging`, merged per topic: top level, type, robot).
    pub firmware_logging: Vec<super::fwlog::LogBlockSpec>,
    /// The radio node that serves its link (`flockd radio-node CONFIG --node NAME` on the
    /// machine its dongle is plugged into, over Zenoh); `None`: this machine.
    pub node: Option<String>,
}

/// Physical parameters of a robot type.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotType {
    /// Type name (`default` when the robot names none).
    pub name: String,
    /// Take-off mass, kg.
    pub mass_kg: f64,
    /// PWM thrust that holds hover on a full battery.
    pub hover_thrust_pwm: u16,
}

/// Radio options.
#[derive(Debug, Clone)]
pub struct RadioConfig {
    /// Dongles whose model is known.
    pub dongles: Vec<DongleInfo>,
    /// Setpoints per second per UAV; divides the control rate.
    pub setpoint_rate_hz: RateHz,
    /// How poses are streamed.
    pub pose_streaming: PoseStreaming,
    /// Pose updates per second per UAV.
    pub pose_rate_hz: RateHz,
    /// How often each broadcast packet is sent (broadcasts are not acked).
    pub broadcast_repeats: u8,
    /// A link is lost after this long without an ack.
    pub link_lost_timeout: Duration,
}

impl RadioConfig {
    /// The dongle info for a selector, if declared.
    pub fn dongle(&self, selector: &DongleSelector) -> Option<&DongleInfo> {
        self.dongles.iter().find(|d| d.selector == *selector)
    }
}

/// Where poses come from.
#[derive(Debug, Clone, PartialEq)]
pub enum MocapSource {
    /// Vicon Tracker UDP object stream.
    ViconUdp {
        /// Local address to bind.
        bind: SocketAddr,
        /// Accept datagrams only from this host (`mocap.allowed_sender`); `None` only when the
        /// config says `accept_any_sender: true`.
        allowed_sender: Option<IpAddr>,
        /// …and only from this source port, when the config names one.
        allowed_port: Option<u16>,
    },
    /// Vicon DataStream (TCP).
    ViconDataStream {
        /// The Vicon server.
        server: SocketAddr,
    },
    /// The simulator.
    Sim,
    /// A recorded capture.
    Replay {
        /// The capture file (resolved against the config directory).
        file: PathBuf,
    },
}

/// Axis-aligned flight volume, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightVolume {
    /// Lower corner.
    pub min_m: Vector3<f64>,
    /// Upper corner.
    pub max_m: Vector3<f64>,
}

impl FlightVolume {
    /// Whether `p` is inside (bounds inclusive).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|k| {
            let (lo, hi, v) = (self.min_m.get(k), self.max_m.get(k), p.get(k));
            matches!((lo, hi, v), (Some(lo), Some(hi), Some(v)) if lo <= v && v <= hi)
        })
    }
}

/// Motion-capture options.
#[derive(Debug, Clone)]
pub struct MocapConfig {
    /// The source.
    pub source: MocapSource,
    /// A body is invalid after this many frames without it.
    pub stale_frames: u32,
    /// The frame rate the stream is expected at (the Tracker's output rate), Hz: frame periods
    /// for staleness and the rate alert.
    pub rate_hz: u32,
    /// Positions outside are rejected (and trigger the failsafe).
    pub flight_volume: FlightVolume,
    /// Outlier gate: a jump implying more than this speed is rejected, m/s.
    pub max_speed_mps: f64,
}

/// Measurement-noise assumption (controller-math §2): Gaussian truncated at 3σ per component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Position noise σ per component, m.
    pub sigma_pos_m: f64,
    /// Velocity noise σ per component, m/s.
    pub sigma_vel_mps: f64,
    /// Bound on the leader reference error ‖μ0‖, m (0 for a virtual leader).
    pub leader_bound_m: f64,
}

/// Bounds on the stacked noise vectors μ1, μ2 ∈ R^{Nn} and μ0 ∈ R^n (controller-math §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseBounds {
    /// μ_{1,B}, m.
    pub mu1_m: f64,
    /// μ_{2,B}, m/s.
    pub mu2_mps: f64,
    /// μ_{0,B}, m.
    pub mu0_m: f64,
}

impl NoiseModel {
    /// μ_{k,B} = 3σ_k √(N·n) with n = 2 (the x–y consensus).
    pub fn bounds(&self, n_agents: usize) -> NoiseBounds {
        let scale = 3.0 * ((2 * n_agents) as f64).sqrt();
        NoiseBounds {
            mu1_m: scale * self.sigma_pos_m,
            mu2_mps: scale * self.sigma_vel_mps,
            mu0_m: self.leader_bound_m,
        }
    }
}

/// Controller gains and limits.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// Control loop rate.
    pub rate_hz: RateHz,
    /// Sliding-surface gain λ (equal for all agents), 1/s.
    pub lambda_per_s: f64,
    /// Riccati state weight Q (2×2 SPD).
    pub q: Matrix2<f64>,
    /// Riccati input weight R (2×2 SPD).
    pub r: Matrix2<f64>,
    /// Roll/pitch setpoint clip, deg.
    pub tilt_limit_deg: f64,
    /// Altitude P gain, 1/s².
    pub k_pz: f64,
    /// Altitude D gain, 1/s.
    pub k_dz: f64,
    /// Altitude I gain, 1/s³.
    pub k_iz: f64,
    /// Clamp on the integral's contribution to a_z, m/s².
    pub integral_limit_mps2: f64,
    /// Yaw P gain, 1/s.
    pub k_psi: f64,
    /// Yaw-rate command clip, deg/s.
    pub yaw_rate_limit_deg_s: f64,
    /// Default hover thrust (robot types may override), PWM.
    pub hover_thrust_pwm: u16,
    /// Thrust command lower clip, PWM.
    pub thrust_min_pwm: u16,
    /// Thrust command upper clip, PWM.
    pub thrust_max_pwm: u16,
    /// Noise assumption for the bound report.
    pub noise: NoiseModel,
}

/// Trust-based edge weighting (paper Section 5).
#[derive(Debug, Clone)]
pub struct TrustConfig {
    /// Whether d_ij is adapted (off: d_ij ≡ 1).
    pub enabled: bool,
    /// Default θ, m.
    pub theta_default_m: f64,
    /// θ_ij per edge (row i listens to column j), m; the default where not overridden.
    pub theta_m: nalgebra::DMatrix<f64>,
    /// Trust adaptation rate η, 1/s.
    pub eta_per_s: f64,
}

/// Failsafe thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeConfig {
    /// Land the swarm or only the UAV when its link is lost.
    pub link_lost_action: LinkLostAction,
    /// A UAV without a valid mocap pose holds (levels out, keeps its thrust) this long; then it
    /// counts as lost and the swarm lands.
    pub mocap_stale_hold: Duration,
    /// Default battery threshold (robots may override), V.
    pub battery_low_v: f64,
    /// Consecutive missed control deadlines that trigger landing.
    pub loop_overrun_count: u32,
    /// Hand a Crazyflie whose link is failing, or whose poses are lost, in flight to its
    /// onboard high-level commander for a landing (default true).
    pub onboard_landing: bool,
    /// …after this long without an ack (default 100 ms; below the firmware's 500 ms watchdog).
    pub onboard_landing_after_ms: u32,
}

/// One mission step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissionStep {
    /// When, from mission start.
    pub at: Duration,
    /// What.
    pub action: MissionAction,
}

/// Mission timings.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionConfig {
    /// What starts the script on `flockd run` (default: the operator's take-off).
    pub start: MissionStart,
    /// Take-off target height, m.
    pub takeoff_height_m: f64,
    /// Take-off ramp duration.
    pub takeoff_duration: Duration,
    /// Hover hold between take-off and consensus (used for the default script).
    pub hover_hold: Duration,
    /// Landing ramp duration.
    pub land_duration: Duration,
    /// Steps in time order; the first is a take-off.
    pub script: Vec<MissionStep>,
}

/// Recording options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingConfig {
    /// Write a run folder.
    pub enabled: bool,
    /// Parent directory of run folders (relative to the working directory).
    pub out_dir: PathBuf,
    /// Also write `run.mcap` (Foxglove-readable) into the run folder.
    pub mcap: bool,
}

/// Simulated measurement noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioNoise {
    /// Position noise σ, m.
    pub sigma_pos_m: Option<f64>,
    /// Uniform position noise in ±this per axis, m.
    pub bounded_m: f64,
    /// Probability per body per frame of an outlier.
    pub outlier_prob: f64,
    /// Outlier jump per axis, m.
    pub outlier_m: f64,
    /// Probability per body per frame of being left out (occlusion).
    pub dropout_prob: f64,
    /// Probability per frame that the whole frame is lost.
    pub frame_drop_prob: f64,
    /// Probability per frame of being delayed by `delay_frames`.
    pub delay_prob: f64,
    /// Frames a delayed frame is held back.
    pub delay_frames: u32,
}

/// What a scripted fault does (see `raw::FaultKind`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultEffect {
    /// Radio link cut.
    LinkOutage,
    /// Radio packets lost with this probability each way.
    LinkLoss {
        /// Loss probability 0..=1.
        loss: f64,
    },
    /// Mocap measurement offset.
    MocapBias {
        /// Offset, m.
        offset_m: Vector3<f64>,
    },
    /// Ignores commands, holds slot + offset.
    Stubborn {
        /// Offset from its slot, m.
        offset_m: Vector3<f64>,
    },
    /// All mocap frames stop.
    MocapStop,
    /// The UAV's dongle is unplugged.
    DongleUnplug,
}

/// One scripted fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Start, from mission start.
    pub at: Duration,
    /// Agent index, when the fault concerns one.
    pub uav: Option<usize>,
    /// What it does.
    pub effect: FaultEffect,
    /// How long (`None`: until the end of the run).
    pub duration: Option<Duration>,
}

/// What a disturbance does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DisturbanceEffect {
    /// Displace by this much over the duration, m.
    Push {
        /// Displacement, m.
        offset_m: Vector3<f64>,
    },
    /// Apply this force over the duration, N.
    Pulse {
        /// Force, N.
        force_n: Vector3<f64>,
    },
}

/// One scripted disturbance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    /// Start, from mission start.
    pub at: Duration,
    /// Agent index (into `Config::robots`).
    pub uav: usize,
    /// What it does.
    pub effect: DisturbanceEffect,
    /// How long.
    pub duration: Duration,
}

/// Simulator scenario (the simulator issue extends this).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioConfig {
    /// RNG seed.
    pub seed: Option<u64>,
    /// The emulated Crazyflies' firmware (`scenario.firmware`, default the newest brushed
    /// release): what each one answers and how its supervisor, watchdog and e-stops behave.
    pub firmware: cfsim::profile::FirmwareProfile,
    /// Rate of the simulated Vicon, Hz (default 100, the Tracker UDP stream's usual rate).
    pub mocap_rate_hz: u32,
    /// Scripted faults.
    pub faults: Vec<Fault>,
    /// Simulated duration.
    pub duration: Option<Duration>,
    /// Measurement noise.
    pub noise: Option<ScenarioNoise>,
    /// Scripted disturbances, in file order.
    pub disturbances: Vec<Disturbance>,
}
