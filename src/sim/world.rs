//! The simulated world: N emulated Crazyflies (airframe + firmware + CRTP services behind an
//! emulated nRF51, crate `flockd-cfsim`) on emulated Crazyradio dongles, a fake Vicon that
//! measures their true state with seeded noise, and the scenario's scripted disturbances and
//! faults. It owns no ground-station logic: in `flockd sim` the daemon's own radio lanes drive
//! its dongles ([`World::take_dongles`]) and it publishes mocap frames into the daemon's mocap
//! slot when they arrive ([`World::connect_mocap`]), stepped by the lock-step executor as a
//! `Participant`; `flockd world` paces it to the wall clock ([`World::standalone`]).
//!
//! Radio: each dongle of the config is an `EmulatedCrazyradio` whose transfers take simulated
//! time from the dongle's USB timing model (on the lane's own clock, as parallel dongles do), so
//! a swarm that does not fit the radio budget also misbehaves here. Link faults and unplugs act
//! through each dongle's `EmulatedControl`; faults on one link combine (the worst loss of every
//! active fault). Physics runs at 1 kHz.
//!
//! Mocap: the fake Vicon (vicon::fake) samples the true poses at the scenario's rate, adds noise,
//! encodes a Tracker UDP datagram and parses it back with the same codec the live receiver uses;
//! each frame reaches the daemon `mocap_latency` after its sample time, not before.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use flocktime::{Duration, Instant, SimClock};
use nalgebra::Vector3;
use radio::dongle::{
    Crazyradio, DongleModel, DriverConfig, EmulatedControl, EmulatedCrazyradio, LinkModel, RateCode,
};
use radio::uri::{DongleSelector, Uri};
use vicon::fake::{FakeVicon, NoiseModel, OutFrame, PoseProvider};
use vicon::{Bodies, Body, BodyName, MocapFrame, Quat};

use super::cf::nrf::Nrf51;
use super::cf::{CfConfig, CrtpDevice, EmulatedCrazyflie};
use super::plant::{AirframeParams, GRAVITY_MPS2};
use crate::config::{Config, DisturbanceEffect, FaultEffect, ScenarioConfig};
use crate::runtime::lockstep::Participant;
use crate::runtime::wires::MocapPorts;

/// Physics step.
const PHYSICS_STEP: Duration = Duration::from_millis(1);

/// One emulated Crazyflie behind its nRF51, shared by the world (physics) and its dongle (air).
pub type SharedCf = Arc<Mutex<Nrf51<EmulatedCrazyflie>>>;

/// A world Crazyflie seen without its radio: CRTP straight to the STM32 side, as cflib's SITL UDP
/// format carries it (no safelink, no null-packet side channel).
#[derive(Debug, Clone)]
pub struct UdpFacing(pub SharedCf);

impl CrtpDevice for UdpFacing {
    fn uplink(&mut self, now: Instant, frame: &[u8]) {
        if let Ok(mut g) = self.0.lock() {
            g.device_mut().uplink(now, frame);
        }
    }
    fn downlink(&mut self) -> Option<radio::crtp::CrtpPacket> {
        self.0.lock().ok()?.device_mut().downlink()
    }
}

/// Why the world could not be built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The emulated dongle refused to open (a bug in the emulation).
    #[error("emulated dongle: {0}")]
    Dongle(#[from] radio::dongle::Error),
    /// A robot has no `radio://` URI (the simulator maps other URIs onto a virtual dongle).
    #[error("robot {0}: the simulated world flies radio:// robots only")]
    NotRadio(String),
    /// A robot name is not a valid mocap name.
    #[error("robot {0}: mocap name is too long")]
    Name(String),
}

struct SimDongle {
    selector: Option<DongleSelector>,
    control: EmulatedControl,
    /// (uav, peer index on the emulated dongle)
    members: Vec<(usize, usize)>,
    /// The link model last set per member (faults combined).
    models: Vec<LinkModel>,
    unplugged: bool,
}

/// One emulated dongle handed to the daemon: its selector (`None`: the virtual dongle of
/// robots without a `radio://` URI), the driver, and the simulated clock its transfers advance.
pub type WorldDongle = (
    Option<DongleSelector>,
    Crazyradio<EmulatedCrazyradio>,
    SimClock,
);

/// Truth snapshot handed to the fake Vicon.
#[derive(Debug, Clone, Default)]
struct Snapshot {
    bodies: Bodies,
}

#[derive(Debug, Clone, Default)]
struct SharedSnapshot(Arc<Mutex<Snapshot>>);

impl PoseProvider for SharedSnapshot {
    fn poses(&mut self, _t: Duration, out: &mut Bodies) {
        if let Ok(s) = self.0.lock() {
            *out = s.bodies;
        }
    }
}

/// Counters of the world.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorldCounters {
    /// Mocap frames generated.
    pub mocap_frames: u64,
    /// Mocap frames that reached the daemon's slot.
    pub mocap_delivered: u64,
    /// Mocap datagrams that failed to encode or parse (should stay 0).
    pub mocap_codec_errors: u64,
}

/// The simulated world.
pub struct World {
    now: Instant,
    cfs: Vec<SharedCf>,
    dongles: Vec<SimDongle>,
    radios: Vec<WorldDongle>,
    /// uav → (dongle, member) for fault lookups.
    route: Vec<(usize, usize)>,
    vicon: FakeVicon<SharedSnapshot>,
    snapshot: SharedSnapshot,
    names: Vec<BodyName>,
    mocap_period: Duration,
    mocap_latency: Duration,
    next_mocap: Instant,
    out_frames: Vec<OutFrame>,
    in_flight: VecDeque<MocapFrame>,
    ready: Vec<MocapFrame>,
    datagram: Vec<u8>,
    scenario: ScenarioConfig,
    slot_m: Vec<Vector3<f64>>,
    push_anchor: Vec<Option<Vector3<f64>>>,
    counters: WorldCounters,
    mission_start: Instant,
    keep_datagrams: bool,
    datagrams: Vec<Vec<u8>>,
    mocap_out: Option<MocapPorts>,
    truth: Arc<Mutex<Vec<Vector3<f64>>>>,
    /// `mocap: {kind: replay}`: the capture whose frames replace the world's own, and the
    /// (capture time of its first frame, world time it is delivered at).
    /// (Boxed: the source holds several frame buffers.)
    replay: Option<Box<Replay>>,
    replay_next: Option<MocapFrame>,
    replay_start: Instant,
    /// The world's own mocap is off for good (a replay replaced it).
    replaying: bool,
}

/// A replayed capture and (capture time of its first frame, world time it is delivered at).
type Replay = (vicon::capture::ReplaySource, Option<(Instant, Instant)>);

/// The emulated dongle for dongle `sel`: the profile its declared kind and firmware give (the
/// unkind case when the firmware is not declared: `config::DongleInfo::emulated_model`). The
/// virtual dongle of robots without a `radio://` URI, and dongles the config does not declare,
/// are Crazyradio 2.0s on the newest firmware in inline mode.
fn model_of(c: &Config, sel: Option<&DongleSelector>) -> DongleModel {
    sel.and_then(|s| c.radio.dongle(s))
        .map_or(DongleModel::CR2_LATEST, |d| d.emulated_model())
}

impl World {
    /// Build the world for `c` with RNG `seed`, everything on the floor at the initial positions,
    /// every robot on an emulated dongle (its `radio://` URI names which). Scripted disturbance
    /// and fault times count from `mission_start`.
    pub fn new(c: &Config, seed: u64, mission_start: Instant) -> Result<Self, WorldError> {
        Self::build(c, seed, mission_start, true)
    }

    /// A world whose Crazyflies are not on emulated dongles: the harness serves them some other
    /// way (`flockd world` serves each on UDP through [`UdpFacing`]) and mocap frames are also
    /// kept as raw Tracker datagrams ([`World::take_datagrams`]).
    pub fn standalone(c: &Config, seed: u64) -> Result<Self, WorldError> {
        Self::build(c, seed, Instant::ZERO, false)
    }

    fn build(
        c: &Config,
        seed: u64,
        mission_start: Instant,
        attach_radio: bool,
    ) -> Result<Self, WorldError> {
        let scenario = c.scenario.clone().unwrap_or(ScenarioConfig {
            seed: None,
            firmware: cfsim::profile::FirmwareProfile::default(),
            mocap_rate_hz: 100,
            faults: Vec::new(),
            duration: None,
            noise: None,
            disturbances: Vec::new(),
        });
        let now = Instant::ZERO;
        let mut cfs = Vec::new();
        let mut dongles: Vec<SimDongle> = Vec::new();
        let mut radios: Vec<WorldDongle> = Vec::new();
        let mut route = Vec::new();
        let mut names = Vec::new();
        for (i, r) in c.robots.iter().enumerate() {
            let (selector, channel, rate, address) = match &r.uri {
                Uri::Radio(u) => (
                    Some(u.dongle),
                    u.channel.get(),
                    RateCode::from(u.rate),
                    u.address.0,
                ),
                _ if attach_radio => return Err(WorldError::NotRadio(r.name.clone())),
                _ => (
                    None,
                    80,
                    RateCode::R2M,
                    [0xE7, 0xE7, 0xE7, 0xE7, u8::try_from(i + 1).unwrap_or(0xFF)],
                ),
            };
            let address_u64 = address
                .iter()
                .fold(0u64, |acc, b| (acc << 8) | u64::from(*b));
            let airframe = AirframeParams {
                mass_kg: r.robot_type.mass_kg,
                ..AirframeParams::default()
            };
            let cf = EmulatedCrazyflie::new(
                CfConfig {
                    address: address_u64,
                    airframe,
                    firmware: super::firmware::FirmwareParams {
                        hover_pwm: f64::from(r.robot_type.hover_thrust_pwm),
                        drift_mps2: cfsim::estimator::default_drift_mps2(
                            u8::try_from(i + 1).unwrap_or(u8::MAX),
                        ),
                        ..Default::default()
                    },
                    start_pos_m: r.initial_position_m,
                    profile: scenario.firmware,
                    ..CfConfig::default()
                },
                now,
            );
            let shared: SharedCf = Arc::new(Mutex::new(Nrf51::new(cf, channel, rate, address)));
            names.push(
                BodyName::from_str(&r.mocap_name).map_err(|_| WorldError::Name(r.name.clone()))?,
            );
            if !attach_radio {
                cfs.push(shared);
                route.push((usize::MAX, usize::MAX));
                continue;
            }
            let d_idx = match dongles.iter().position(|d| d.selector == selector) {
                Some(k) => k,
                None => {
                    let clock = SimClock::new();
                    let model = model_of(c, selector.as_ref());
                    let emu = EmulatedCrazyradio::new(
                        model,
                        clock.clone(),
                        seed ^ (0x5EED_0000 + dongles.len() as u64),
                    );
                    let control = emu.control();
                    radios.push((
                        selector,
                        Crazyradio::open(emu, DriverConfig::default())?,
                        clock.clone(),
                    ));
                    dongles.push(SimDongle {
                        selector,
                        control,
                        members: Vec::new(),
                        models: Vec::new(),
                        unplugged: false,
                    });
                    dongles.len() - 1
                }
            };
            let (Some(d), Some((_, radio, _))) = (dongles.get_mut(d_idx), radios.get_mut(d_idx))
            else {
                return Err(WorldError::Name(r.name.clone()));
            };
            let peer = radio
                .backend_mut()
                .add_peer(Box::new(shared.clone()), LinkModel::PERFECT);
            route.push((d_idx, d.members.len()));
            d.members.push((i, peer));
            d.models.push(LinkModel::PERFECT);
            cfs.push(shared);
        }
        // Spare dongles: on their primary's channel, hearing the same Crazyflies, transferring on
        // the primary lane's clock (the lane switches to its spare when the primary fails).
        for spare in c.radio.dongles.iter().filter(|d| d.spare_for.is_some()) {
            let Some(k) = dongles
                .iter()
                .position(|d| d.selector.is_some() && d.selector == spare.spare_for)
            else {
                continue;
            };
            let (Some(primary), Some((_, _, clock))) = (dongles.get(k), radios.get(k)) else {
                continue;
            };
            let mut emu = EmulatedCrazyradio::new(
                spare.emulated_model(),
                clock.clone(),
                seed ^ (0x5EED_5000 + k as u64),
            );
            for &(uav, _) in &primary.members {
                if let Some(cf) = cfs.get(uav) {
                    emu.add_peer(Box::new(cf.clone()), LinkModel::PERFECT);
                }
            }
            let clock = clock.clone();
            radios.push((
                Some(spare.selector),
                Crazyradio::open(emu, DriverConfig::default())?,
                clock,
            ));
        }
        let sigma = scenario
            .noise
            .as_ref()
            .and_then(|n| n.sigma_pos_m)
            .unwrap_or(0.0);
        let noise = scenario
            .noise
            .as_ref()
            .map_or(NoiseModel::default(), |n| NoiseModel {
                gaussian_sigma_m: sigma,
                bounded_m: n.bounded_m,
                outlier_prob: n.outlier_prob,
                outlier_m: n.outlier_m,
                dropout_prob: n.dropout_prob,
                frame_drop_prob: n.frame_drop_prob,
                delay_prob: n.delay_prob,
                delay_frames: n.delay_frames,
            });
        let snapshot = SharedSnapshot::default();
        let rate = f64::from(scenario.mocap_rate_hz.max(1));
        let vicon = FakeVicon::new(snapshot.clone(), noise, rate, 1, seed);
        let mocap_period = vicon.period();
        let slot_m = c
            .robots
            .iter()
            .map(|r| {
                let l = c.graph.leader_m();
                Vector3::new(l.x + r.offset_m.x, l.y + r.offset_m.y, l.z)
            })
            .collect();
        let n = c.robots.len();
        let mut w = World {
            now,
            cfs,
            dongles,
            radios,
            route,
            vicon,
            snapshot,
            names,
            mocap_period,
            mocap_latency: Duration::from_millis(2),
            next_mocap: now,
            out_frames: Vec::with_capacity(4),
            in_flight: VecDeque::with_capacity(8),
            ready: Vec::with_capacity(8),
            datagram: vec![0u8; 1024],
            scenario,
            slot_m,
            push_anchor: vec![None; n],
            counters: WorldCounters::default(),
            mission_start,
            keep_datagrams: !attach_radio,
            datagrams: Vec::new(),
            mocap_out: None,
            truth: Arc::new(Mutex::new(vec![Vector3::zeros(); n])),
            replay: None,
            replay_next: None,
            replay_start: Instant::ZERO,
            replaying: false,
        };
        w.publish_truth();
        Ok(w)
    }

    /// Hand the emulated dongles to the daemon (once; later calls return none).
    pub fn take_dongles(&mut self) -> Vec<WorldDongle> {
        std::mem::take(&mut self.radios)
    }

    /// Keep every bulk OUT transfer each emulated dongle receives, with its simulated time.
    pub fn record_usb_out(&self) {
        for d in &self.dongles {
            d.control.record_out();
        }
    }

    /// The bulk OUT transfers recorded per dongle (taken).
    pub fn take_usb_out(&self) -> Vec<Vec<(Instant, Vec<u8>)>> {
        self.dongles
            .iter()
            .map(|d| d.control.take_out_log())
            .collect()
    }

    /// Publish each mocap frame into the daemon's slot when it arrives.
    pub fn connect_mocap(&mut self, ports: MocapPorts) {
        self.mocap_out = Some(ports);
    }

    /// Replace the world's mocap by a `flockd capture` file from `start` on: its frames arrive
    /// at their recorded spacing, the first at `start`, decoded by the live receiver's pipeline
    /// (stream guard and frame assembly included). Open loop: the simulated Crazyflies do not
    /// move the replayed bodies. After the capture's last frame no mocap comes (the daemon's
    /// mocap-stale failsafe then acts, as it would live).
    pub fn set_mocap_replay(&mut self, src: vicon::capture::ReplaySource, start: Instant) {
        self.replay = Some(Box::new((src, None)));
        self.replay_next = None;
        self.replay_start = start;
        self.replaying = true;
    }

    fn replay_due(&mut self) {
        let Some((src, origin)) = self.replay.as_deref_mut() else {
            return;
        };
        loop {
            if self.replay_next.is_none() {
                match vicon::MocapSource::recv_timeout(src, flocktime::Duration::ZERO) {
                    Ok(Some(f)) => self.replay_next = Some(*f),
                    Ok(None) => return,
                    Err(_) => {
                        self.replay = None;
                        return;
                    }
                }
            }
            let Some(mut f) = self.replay_next else {
                return;
            };
            let (cap0, w0) = *origin.get_or_insert((f.rx_time, self.replay_start));
            let due = w0 + f.rx_time.saturating_duration_since(cap0);
            if due > self.now {
                return;
            }
            f.rx_time = due;
            self.in_flight.push_back(f);
            self.counters.mocap_frames += 1;
            self.replay_next = None;
        }
    }

    /// Current world time.
    pub fn now(&self) -> Instant {
        self.now
    }

    /// Number of UAVs.
    pub fn len(&self) -> usize {
        self.cfs.len()
    }

    /// True without UAVs.
    pub fn is_empty(&self) -> bool {
        self.cfs.is_empty()
    }

    /// Counters.
    pub fn counters(&self) -> WorldCounters {
        self.counters
    }

    /// The emulated Crazyflies (for `flockd world`, tests and the summary).
    pub fn crazyflies(&self) -> &[SharedCf] {
        &self.cfs
    }

    /// True positions, m.
    pub fn truth_into(&self, out: &mut Vec<Vector3<f64>>) {
        out.clear();
        for cf in &self.cfs {
            let p = cf
                .lock()
                .map(|c| c.device().truth().pos_m)
                .unwrap_or_else(|_| Vector3::repeat(f64::NAN));
            out.push(p);
        }
    }

    /// A handle on the true positions as of the last physics step (for the run record).
    pub fn truth_handle(&self) -> Arc<Mutex<Vec<Vector3<f64>>>> {
        Arc::clone(&self.truth)
    }

    fn publish_truth(&mut self) {
        let truth = Arc::clone(&self.truth);
        let Ok(mut t) = truth.lock() else { return };
        self.truth_into(&mut t);
    }

    /// Raw Tracker UDP datagrams generated since the last call (standalone worlds only).
    pub fn take_datagrams(&mut self, out: &mut Vec<Vec<u8>>) {
        out.clear();
        out.append(&mut self.datagrams);
    }

    /// Mocap frames that have arrived (rx time ≤ the world time) and were not published to a
    /// daemon; drained by the caller.
    pub fn take_mocap(&mut self, out: &mut Vec<MocapFrame>) {
        out.clear();
        out.append(&mut self.ready);
    }

    fn active(&self, at: Duration, dur: Option<Duration>) -> bool {
        let t = self.now - self.mission_start;
        t >= at && dur.map_or(true, |d| t < at + d)
    }

    /// Link faults combine: each link gets the worst loss of every fault active on it now
    /// (perfect when none is); a dongle is unplugged while any unplug fault on it is active.
    /// The link model now applied to UAV `uav`'s link (of the active scenario faults on it, the
    /// one that started last; a fault that ends leaves the others acting).
    pub fn link_model(&self, uav: usize) -> Option<LinkModel> {
        let &(d, m) = self.route.get(uav)?;
        self.dongles.get(d)?.models.get(m).copied()
    }

    fn apply_faults(&mut self) {
        let mut models: Vec<Vec<LinkModel>> = self
            .dongles
            .iter()
            .map(|d| vec![LinkModel::PERFECT; d.members.len()])
            .collect();
        let mut unplugged = vec![false; self.dongles.len()];
        // Faults on one link stack in time order: of those active now, the one that started
        // last sets the link (so a drone can leave range in steps and come back), and when it
        // ends the earlier ones act again — never a reset to perfect while one is active.
        let mut started: Vec<Vec<Option<Duration>>> = self
            .dongles
            .iter()
            .map(|d| vec![None; d.members.len()])
            .collect();
        for f in &self.scenario.faults {
            if !self.active(f.at, f.duration) {
                continue;
            }
            let Some(&(d, m)) = f.uav.and_then(|u| self.route.get(u)) else {
                continue;
            };
            let loss = match f.effect {
                FaultEffect::LinkOutage => 1.0,
                FaultEffect::LinkLoss { loss } => loss,
                FaultEffect::DongleUnplug => {
                    if let Some(u) = unplugged.get_mut(d) {
                        *u = true;
                    }
                    continue;
                }
                FaultEffect::MocapBias { .. }
                | FaultEffect::Stubborn { .. }
                | FaultEffect::MocapStop => continue,
            };
            let (Some(l), Some(since)) = (
                models.get_mut(d).and_then(|v| v.get_mut(m)),
                started.get_mut(d).and_then(|v| v.get_mut(m)),
            ) else {
                continue;
            };
            // Ties (same start): the worse one.
            let later = !since.is_some_and(|t| f.at < t || (f.at == t && loss <= l.uplink_loss));
            if later {
                *since = Some(f.at);
                *l = LinkModel::lossy(loss, loss);
            }
        }
        for ((d, want), unplug) in self.dongles.iter_mut().zip(models).zip(unplugged) {
            for (k, w) in want.into_iter().enumerate() {
                let (Some(cur), Some(&(_, peer))) = (d.models.get_mut(k), d.members.get(k)) else {
                    continue;
                };
                if *cur != w {
                    *cur = w;
                    d.control.set_link(peer, w);
                }
            }
            if d.unplugged != unplug {
                d.unplugged = unplug;
                d.control.set_plugged(!unplug);
            }
        }
    }

    fn external_force(
        &mut self,
        uav: usize,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
        mass: f64,
    ) -> Vector3<f64> {
        let t = self.now - self.mission_start;
        let mut f = Vector3::zeros();
        // A hand: critically damped spring toward the target, ω = 4 rad/s.
        let omega = 4.0;
        let hand = |target: Vector3<f64>| {
            let k = mass * omega * omega;
            let c = 2.0 * mass * omega;
            let mut h = (target - pos) * k - vel * c;
            h.z = 0.0;
            h
        };
        for d in &self.scenario.disturbances {
            if d.uav != uav {
                continue;
            }
            let on = t >= d.at && t < d.at + d.duration;
            match d.effect {
                DisturbanceEffect::Pulse { force_n } if on => f += force_n,
                DisturbanceEffect::Push { offset_m } => {
                    let anchor = self.push_anchor.get_mut(uav);
                    if on {
                        if let Some(a) = anchor {
                            let start = *a.get_or_insert(pos);
                            f += hand(start + offset_m);
                        }
                    } else if t >= d.at + d.duration {
                        if let Some(a) = anchor {
                            *a = None;
                        }
                    }
                }
                DisturbanceEffect::Pulse { .. } => {}
            }
        }
        for fl in &self.scenario.faults {
            if fl.uav != Some(uav) {
                continue;
            }
            if let FaultEffect::Stubborn { offset_m } = fl.effect {
                let on = t >= fl.at && fl.duration.map_or(true, |d| t < fl.at + d);
                if on && pos.z > 0.05 {
                    if let Some(slot) = self.slot_m.get(uav) {
                        f += hand(slot + offset_m);
                    }
                }
            }
        }
        f
    }

    /// Advance the world to `to`: 1 kHz physics, the scripted faults, the fake Vicon's frames as
    /// they fall due, and the frames that have arrived by `to` handed on (to the connected daemon's
    /// mocap slot, else kept for [`World::take_mocap`]).
    pub fn advance_to(&mut self, to: Instant) {
        while self.now < to {
            self.apply_faults();
            let step_end = (self.now + PHYSICS_STEP).min(to);
            let dt_s = (step_end - self.now).as_secs_f64();
            for uav in 0..self.cfs.len() {
                let Some(cf) = self.cfs.get(uav).cloned() else {
                    continue;
                };
                let (s, mass) = match cf.lock() {
                    Ok(g) => (*g.device().truth(), g.device().config().airframe.mass_kg),
                    Err(_) => continue,
                };
                let f = self.external_force(uav, s.pos_m, s.vel_mps, mass);
                if let Ok(mut g) = cf.lock() {
                    g.device_mut().step(step_end, dt_s, f);
                };
            }
            self.now = step_end;
            while self.next_mocap <= self.now {
                let t = self.next_mocap;
                self.next_mocap = t + self.mocap_period;
                self.mocap_frame(t);
            }
            self.replay_due();
        }
        self.apply_faults();
        self.publish_truth();
        while self
            .in_flight
            .front()
            .is_some_and(|f| f.rx_time <= self.now)
        {
            let Some(f) = self.in_flight.pop_front() else {
                break;
            };
            match &self.mocap_out {
                Some(p) => {
                    p.slot.publish(&f);
                    p.counters.mocap_frames.fetch_add(1, Ordering::Relaxed);
                    p.control_bell.ring();
                    self.counters.mocap_delivered += 1;
                }
                None => self.ready.push(f),
            }
        }
    }

    fn mocap_frame(&mut self, t: Instant) {
        let t_d = t - self.mission_start;
        let stopped = self.scenario.faults.iter().any(|f| {
            matches!(f.effect, FaultEffect::MocapStop)
                && t_d >= f.at
                && f.duration.map_or(true, |d| t_d < f.at + d)
        });
        // Truth snapshot, with any biased agent's offset applied to what the Vicon sees.
        let mut bodies = Bodies::new();
        for (i, cf) in self.cfs.iter().enumerate() {
            let Ok(g) = cf.lock() else { continue };
            let s = g.device().truth();
            let mut p = s.pos_m;
            for f in &self.scenario.faults {
                if let (Some(u), FaultEffect::MocapBias { offset_m }) = (f.uav, f.effect) {
                    if u == i && t_d >= f.at && f.duration.map_or(true, |d| t_d < f.at + d) {
                        p += offset_m;
                    }
                }
            }
            let h = 0.5 * s.yaw_rad;
            let _ = bodies.push(Body {
                name: self.names.get(i).copied().unwrap_or_default(),
                pos_m: [p.x, p.y, p.z],
                quat: Quat {
                    w: h.cos(),
                    x: 0.0,
                    y: 0.0,
                    z: h.sin(),
                },
                occluded: false,
            });
        }
        if let Ok(mut s) = self.snapshot.0.lock() {
            s.bodies = bodies;
        }
        self.vicon.step(&mut self.out_frames);
        if self.replaying {
            return;
        }
        self.counters.mocap_frames += 1;
        if stopped {
            return;
        }
        let rx = t + self.mocap_latency;
        for of in &self.out_frames {
            let items: Vec<vicon::udp::wire::ObjectItem<'_>> = of
                .bodies
                .as_slice()
                .iter()
                .map(|b| {
                    // Only yaw is simulated: R = Rz(yaw), so the Euler XYZ angles are (0, 0, yaw).
                    let yaw = 2.0 * b.quat.z.atan2(b.quat.w);
                    vicon::udp::wire::ObjectItem {
                        name: b.name.as_str(),
                        trans_mm: [
                            b.pos_m[0] * 1000.0,
                            b.pos_m[1] * 1000.0,
                            b.pos_m[2] * 1000.0,
                        ],
                        rot_xyz_rad: [0.0, 0.0, yaw],
                    }
                })
                .collect();
            // One datagram per 13 objects under one frame number (what a 1024-byte Tracker
            // datagram holds; the split itself is our assumption, mocap.md §1.3/§7, as in
            // `vicon::fake::udp`), each decoded as the live receiver does and merged.
            let mut frame = MocapFrame {
                frame_no: of.frame_no,
                rx_time: rx,
                ..MocapFrame::default()
            };
            let mut ok = true;
            let mut part = MocapFrame::default();
            let per = vicon::fake::udp::OBJECTS_PER_DATAGRAM;
            for chunk in items.chunks(per).chain(items.is_empty().then_some(&[][..])) {
                let bytes = vicon::udp::wire::emit(of.frame_no, chunk, None, &mut self.datagram)
                    .ok()
                    .and_then(|n| self.datagram.get(..n));
                let Some(bytes) = bytes else {
                    ok = false;
                    continue;
                };
                if self.keep_datagrams {
                    if self.datagrams.len() < 64 {
                        self.datagrams.push(bytes.to_vec());
                    }
                    continue;
                }
                match vicon::udp::wire::decode_lenient(bytes, rx, &mut part) {
                    Ok(d) if d.skipped == 0 => {
                        for b in part.bodies.as_slice() {
                            ok &= frame.bodies.push(*b).is_ok();
                        }
                    }
                    _ => ok = false,
                }
            }
            if self.keep_datagrams {
                continue;
            }
            if ok {
                self.in_flight.push_back(frame);
            } else {
                self.counters.mocap_codec_errors += 1;
            }
        }
    }

    /// Gravity, for callers that model a hand or wind in newtons.
    pub const GRAVITY_MPS2: f64 = GRAVITY_MPS2;
}

impl Participant for World {
    fn step(&mut self, now: Instant) -> Instant {
        self.advance_to(now);
        now + PHYSICS_STEP
    }
}
