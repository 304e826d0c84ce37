//! The simulated world: N emulated Crazyflies (airframe + firmware + CRTP services behind an
//! emulated nRF51) on emulated Crazyradio dongles, a fake Vicon that measures their true state
//! with seeded noise, and the scenario's scripted disturbances and faults. Advanced in lock-step
//! simulated time by the harness (`sim::run`) or paced to the wall clock (`flockd world`).
//!
//! Radio: each dongle of the config (robots on `udp://` share one virtual Crazyradio 2.0) is an
//! `EmulatedCrazyradio` driven by `radio::link::scheduler` exactly as the live radio thread drives
//! a real one; its transfers take simulated time from the dongle's USB timing model, so a swarm
//! that does not fit the radio budget also misbehaves here. Physics runs at 1 kHz; radio transfers
//! are interleaved with it millisecond by millisecond.
//!
//! Mocap: the fake Vicon (vicon::fake) samples the true poses at the scenario's rate, adds noise,
//! encodes a Tracker UDP datagram and parses it back with the same codec the live receiver uses.

use std::sync::{Arc, Mutex};

use flocktime::{Clock as _, Duration, Instant, SimClock};
use nalgebra::Vector3;
use radio::crtp::commander::RpytSetpoint;
use radio::crtp::intent::SafetyIntent;
use radio::crtp::quat::{CompressedQuat, Quat as CrtpQuat};
use radio::crtp::{CrtpPacket, ProtocolVersion};
use radio::dongle::{
    Crazyradio, DongleModel, DriverConfig, EmulatedCrazyradio, LinkModel, RadioTarget, RateCode,
};
use radio::link::budget::PoseMode;
use radio::link::scheduler::{execute, PoseItem, Scheduler, SchedulerConfig};
use radio::link::LinkConfig;
use radio::uri::{DongleSelector, Uri};
use vicon::fake::{FakeVicon, NoiseModel, OutFrame, PoseProvider};
use vicon::{Bodies, Body, BodyName, MocapFrame, Quat};

use super::cf::nrf::Nrf51;
use super::cf::{CfConfig, CrtpDevice, EmulatedCrazyflie};
use super::plant::{AirframeParams, GRAVITY_MPS2};
use crate::config::{
    Config, DisturbanceEffect, DongleKind, FaultEffect, PoseStreaming, ScenarioConfig,
};
use crate::control::Command;
use crate::ground::UavHealth;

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
    /// The scheduler refused a link.
    #[error("radio scheduler: {0}")]
    Link(#[from] radio::link::LinkError),
    /// A robot name is not a valid mocap name.
    #[error("robot {0}: mocap name is too long")]
    Name(String),
}

struct SimDongle {
    selector: Option<DongleSelector>,
    radio: Crazyradio<EmulatedCrazyradio>,
    sched: Scheduler,
    clock: SimClock,
    /// (uav, link index, peer index on the emulated dongle)
    members: Vec<(usize, usize, usize)>,
}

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
    /// Mocap datagrams that failed to encode or parse (should stay 0).
    pub mocap_codec_errors: u64,
    /// Radio transfers carried out.
    pub radio_transfers: u64,
    /// Radio transfers that failed at the USB level.
    pub radio_errors: u64,
    /// Setpoints submitted.
    pub setpoints: u64,
}

/// The simulated world.
pub struct World {
    now: Instant,
    cfs: Vec<SharedCf>,
    dongles: Vec<SimDongle>,
    /// uav → (dongle, link) for quick lookups.
    route: Vec<(usize, usize)>,
    proto: ProtocolVersion,
    vicon: FakeVicon<SharedSnapshot>,
    snapshot: SharedSnapshot,
    names: Vec<BodyName>,
    mocap_period: Duration,
    mocap_latency: Duration,
    next_mocap: Instant,
    out_frames: Vec<OutFrame>,
    ready: Vec<MocapFrame>,
    datagram: Vec<u8>,
    scenario: ScenarioConfig,
    slot_m: Vec<Vector3<f64>>,
    push_anchor: Vec<Option<Vector3<f64>>>,
    pose_every: u32,
    setpoint_every: u32,
    pose_mode: PoseStreaming,
    tick_k: u64,
    counters: WorldCounters,
    killed: bool,
    mission_start: Instant,
    keep_datagrams: bool,
    datagrams: Vec<Vec<u8>>,
}

fn model_of(c: &Config, sel: Option<&DongleSelector>) -> DongleModel {
    match sel.and_then(|s| c.radio.dongle(s)) {
        Some(d) => match (d.kind, d.inline_mode) {
            (DongleKind::Crazyradio2, true) => DongleModel::CR2_LATEST,
            (DongleKind::Crazyradio2, false) => DongleModel::Crazyradio2 { minor: 0 },
            (DongleKind::CrazyradioPa, _) => DongleModel::PaRelease053,
        },
        // Undeclared dongles and udp:// robots: a Crazyradio 2.0 in inline mode.
        None => DongleModel::CR2_LATEST,
    }
}

impl World {
    /// Build the world for `c` with RNG `seed`, everything on the floor at the initial positions.
    /// Scripted disturbance and fault times count from `mission_start`.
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
            mocap_rate_hz: 100,
            faults: Vec::new(),
            duration: None,
            noise: None,
            disturbances: Vec::new(),
        });
        let now = Instant::ZERO;
        let mut cfs = Vec::new();
        let mut dongles: Vec<SimDongle> = Vec::new();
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
                // udp:// and usb:// robots ride a virtual dongle in lock-step simulation.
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
                        ..Default::default()
                    },
                    start_pos_m: r.initial_position_m,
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
                    let radio = Crazyradio::open(emu, DriverConfig::default())?;
                    let pair = matches!(model, DongleModel::PaMaster9955);
                    let sched = Scheduler::new(SchedulerConfig {
                        max_links: c.robots.len().max(1),
                        broadcast_repeats: c.radio.broadcast_repeats,
                        pose_mode: match c.radio.pose_streaming {
                            PoseStreaming::PackedBroadcast => PoseMode::PackedPose,
                            PoseStreaming::Unicast => PoseMode::Unicast,
                        },
                        broadcast_channel: channel,
                        broadcast_rate: rate,
                        pair_broadcasts: pair,
                        ..SchedulerConfig::default()
                    });
                    dongles.push(SimDongle {
                        selector,
                        radio,
                        sched,
                        clock,
                        members: Vec::new(),
                    });
                    dongles.len() - 1
                }
            };
            let d = dongles
                .get_mut(d_idx)
                .ok_or_else(|| WorldError::Name(r.name.clone()))?;
            let peer = d
                .radio
                .backend_mut()
                .add_peer(Box::new(shared.clone()), LinkModel::PERFECT);
            let link = d.sched.add_link(
                RadioTarget {
                    channel,
                    rate,
                    address,
                },
                LinkConfig {
                    stats: radio::link::StatsConfig {
                        link_lost_after: c.radio.link_lost_timeout,
                        ..Default::default()
                    },
                    ..LinkConfig::default()
                },
                now,
            )?;
            d.members.push((i, link, peer));
            route.push((d_idx, link));
            cfs.push(shared);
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
        let control = c.controller.rate_hz.get().max(1);
        let pose_every = (control / c.radio.pose_rate_hz.get().max(1)).max(1);
        let setpoint_every = (control / c.radio.setpoint_rate_hz.get().max(1)).max(1);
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
            route,
            proto: ProtocolVersion(12),
            vicon,
            snapshot,
            names,
            mocap_period,
            mocap_latency: Duration::from_millis(2),
            next_mocap: now,
            out_frames: Vec::with_capacity(4),
            ready: Vec::with_capacity(8),
            datagram: vec![0u8; 1024],
            scenario,
            slot_m,
            push_anchor: vec![None; n],
            pose_every,
            setpoint_every,
            pose_mode: c.radio.pose_streaming,
            tick_k: 0,
            counters: WorldCounters::default(),
            killed: false,
            mission_start,
            keep_datagrams: !attach_radio,
            datagrams: Vec::new(),
        };
        w.handshake();
        Ok(w)
    }

    /// Let every link finish its safelink handshake before the mission starts (as the daemon does
    /// at connect). Takes simulated radio time on each dongle's clock only.
    fn handshake(&mut self) {
        for d in &mut self.dongles {
            for _ in 0..(40 * d.members.len().max(1)) {
                let now = d.clock.now();
                let Some(t) = d.sched.next(now) else { break };
                let clock = d.clock.clone();
                let (_c, err) = execute(&mut d.radio, &mut d.sched, &t, || clock.now());
                self.counters.radio_transfers += 1;
                if err.is_some() {
                    self.counters.radio_errors += 1;
                }
            }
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

    /// What the ground station's radio side knows about each UAV: link up (not lost) and the
    /// battery voltage from telemetry (the emulated CF's `pm.vbat`).
    pub fn health_into(&self, now: Instant, out: &mut Vec<UavHealth>, quality: &mut Vec<f64>) {
        out.clear();
        quality.clear();
        for (i, &(d, l)) in self.route.iter().enumerate() {
            let h = self
                .dongles
                .get(d)
                .and_then(|d| d.sched.link(l))
                .map(|link| {
                    link.health(now.max(self.dongles.get(d).map_or(now, |d| d.clock.now())))
                });
            let (battery, supervisor) = self
                .cfs
                .get(i)
                .and_then(|c| {
                    c.lock().ok().map(|c| {
                        let d = c.device();
                        (d.battery_v(), d.firmware().state_bitfield())
                    })
                })
                .map_or((None, None), |(b, s)| (Some(b), Some(s)));
            out.push(UavHealth {
                link_ok: h.is_some_and(|h| !h.lost),
                battery_v: battery,
                supervisor,
            });
            quality.push(h.map_or(0.0, |h| f64::from(h.quality)));
        }
    }

    /// Queue this tick's commands (one legacy RPYT setpoint per UAV) and, on pose ticks, the
    /// packed poses. A newer setpoint replaces an unsent one (the scheduler's rule).
    pub fn send_commands(&mut self, commands: &[Command]) {
        if self.killed {
            return;
        }
        let k = self.tick_k;
        self.tick_k += 1;
        if self.pose_mode == PoseStreaming::PackedBroadcast && k % u64::from(self.pose_every) == 0 {
            self.submit_poses();
        }
        // Setpoints at `radio.setpoint_rate_hz`, on the same ticks as the live control thread.
        if k % u64::from(self.setpoint_every) != 0 {
            return;
        }
        for (i, c) in commands.iter().enumerate() {
            let Some(&(d, l)) = self.route.get(i) else {
                continue;
            };
            let sp = RpytSetpoint {
                roll_deg: c.roll_deg as f32,
                pitch_deg: c.pitch_deg as f32,
                yaw_rate_dps: c.yaw_rate_dps as f32,
                thrust_pwm: c.thrust_pwm,
            };
            let Ok(pkt) = CrtpPacket::from_message(&sp) else {
                continue;
            };
            let mut buf = [0u8; 32];
            let Ok(n) = pkt.emit(&mut buf) else { continue };
            if let (Some(d), Some(bytes)) = (self.dongles.get_mut(d), buf.get(..n)) {
                if d.sched.submit_setpoint(l, bytes).is_ok() {
                    self.counters.setpoints += 1;
                }
            }
        }
    }

    fn submit_poses(&mut self) {
        for d in &mut self.dongles {
            let mut items = [PoseItem {
                id: 0,
                pos_mm: [0; 3],
                quat_packed: CompressedQuat::IDENTITY.0,
            }; 32];
            let mut n = 0;
            for &(uav, _, _) in &d.members {
                let Some(cf) = self.cfs.get(uav) else {
                    continue;
                };
                let Ok(g) = cf.lock() else { continue };
                let t = g.device().truth();
                let mm = |v: f64| (v * 1000.0).round().clamp(-32768.0, 32767.0) as i16;
                if let Some(slot) = items.get_mut(n) {
                    *slot = PoseItem {
                        id: g.device().id(),
                        pos_mm: [mm(t.pos_m.x), mm(t.pos_m.y), mm(t.pos_m.z)],
                        quat_packed: CompressedQuat::compress(CrtpQuat::from_yaw_rad(
                            t.yaw_rad as f32,
                        ))
                        .0,
                    };
                    n += 1;
                }
            }
            if let Some(it) = items.get(..n) {
                d.sched.submit_poses(it);
            }
        }
    }

    /// Emergency stop: every dongle broadcasts and unicasts it at once, ahead of anything else.
    pub fn emergency_stop(&mut self) {
        self.killed = true;
        // Unicast in the firmware's protocol form, broadcast in the legacy localization form that
        // every firmware accepts (as the live radio thread does).
        let (Ok(uni), Ok(legacy)) = (
            SafetyIntent::EmergencyStop.encode(self.proto),
            SafetyIntent::EmergencyStop.encode(ProtocolVersion(11)),
        ) else {
            return;
        };
        let (mut ub, mut bb) = ([0u8; 32], [0u8; 32]);
        let (Ok(un), Ok(bn)) = (uni.emit(&mut ub), legacy.emit(&mut bb)) else {
            return;
        };
        if let (Some(u), Some(b)) = (ub.get(..un), bb.get(..bn)) {
            for d in &mut self.dongles {
                let _ = d.sched.emergency_stop(u, Some(b));
            }
        }
    }

    /// Raw Tracker UDP datagrams generated since the last call (standalone worlds only).
    pub fn take_datagrams(&mut self, out: &mut Vec<Vec<u8>>) {
        out.clear();
        out.append(&mut self.datagrams);
    }

    /// Mocap frames that have arrived (rx time ≤ the world time); drained by the caller.
    pub fn take_mocap(&mut self, out: &mut Vec<MocapFrame>) {
        out.clear();
        out.append(&mut self.ready);
    }

    fn active(&self, at: Duration, dur: Option<Duration>) -> bool {
        let t = self.now - self.mission_start;
        t >= at && dur.map_or(true, |d| t < at + d)
    }

    fn apply_faults(&mut self) {
        for k in 0..self.scenario.faults.len() {
            let Some(&f) = self.scenario.faults.get(k) else {
                continue;
            };
            let on = self.active(f.at, f.duration);
            let Some(uav) = f.uav else { continue };
            let Some(&(d, _)) = self.route.get(uav) else {
                continue;
            };
            let Some(dongle) = self.dongles.get_mut(d) else {
                continue;
            };
            let peer = dongle.members.iter().find(|m| m.0 == uav).map(|m| m.2);
            match f.effect {
                FaultEffect::LinkOutage => {
                    if let Some(p) = peer {
                        let m = if on {
                            LinkModel::lossy(1.0, 1.0)
                        } else {
                            LinkModel::PERFECT
                        };
                        dongle.radio.backend_mut().set_link(p, m);
                    }
                }
                FaultEffect::LinkLoss { loss } => {
                    if let Some(p) = peer {
                        let m = if on {
                            LinkModel::lossy(loss, loss)
                        } else {
                            LinkModel::PERFECT
                        };
                        dongle.radio.backend_mut().set_link(p, m);
                    }
                }
                FaultEffect::DongleUnplug => {
                    dongle.radio.backend_mut().set_plugged(!on);
                }
                FaultEffect::MocapBias { .. }
                | FaultEffect::Stubborn { .. }
                | FaultEffect::MocapStop => {}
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

    /// Advance the world to `to`: radio transfers interleaved with 1 kHz physics, and the fake
    /// Vicon's frames as they fall due.
    pub fn advance_to(&mut self, to: Instant) {
        self.apply_faults();
        while self.now < to {
            let step_end = (self.now + Duration::from_millis(1)).min(to);
            // Radio: each dongle runs its own transfers up to the end of this millisecond.
            for (di, d) in self.dongles.iter_mut().enumerate() {
                d.clock.set(self.now);
                let mut guard = 0;
                while d.clock.now() < step_end && guard < 64 {
                    guard += 1;
                    let now = d.clock.now();
                    let Some(t) = d.sched.next(now) else { break };
                    let clock = d.clock.clone();
                    let (_c, err) = execute(&mut d.radio, &mut d.sched, &t, || clock.now());
                    self.counters.radio_transfers += 1;
                    if err.is_some() {
                        self.counters.radio_errors += 1;
                        // A failed transfer still takes time; never spin in place.
                        if d.clock.now() <= now {
                            d.clock.set(now + Duration::from_micros(500));
                        }
                    }
                    let _ = di;
                }
            }
            // Physics.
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
            // Mocap.
            while self.next_mocap <= self.now {
                let t = self.next_mocap;
                self.next_mocap = t + self.mocap_period;
                self.mocap_frame(t);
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
            let bytes = vicon::udp::wire::emit(of.frame_no, &items, None, &mut self.datagram)
                .ok()
                .and_then(|n| self.datagram.get(..n));
            if self.keep_datagrams {
                if let Some(b) = bytes {
                    if self.datagrams.len() < 64 {
                        self.datagrams.push(b.to_vec());
                    }
                }
                continue;
            }
            let ok = bytes
                .and_then(|bytes| vicon::udp::wire::ObjectStream::parse(bytes).ok())
                .and_then(|stream| {
                    let mut frame = MocapFrame::default();
                    stream.to_frame(rx, &mut frame).ok().map(|()| frame)
                });
            match ok {
                Some(frame) => self.ready.push(frame),
                None => self.counters.mocap_codec_errors += 1,
            }
        }
    }

    /// Gravity, for callers that model a hand or wind in newtons.
    pub const GRAVITY_MPS2: f64 = GRAVITY_MPS2;
}
