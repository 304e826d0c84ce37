//! The control tick: the paper's Steps 1–4 for all UAVs as one pure stage. [`Tick::step`] takes
//! `now`, the latest mocap measurements, the per-UAV link health, the events of this tick and the
//! leader reference, advances the mission state machine and the trust weights in
//! [`TickState`], and returns one [`Command`] per UAV plus a [`TickRecord`] (what `ticks.csv`
//! needs). O(N + E) per tick, no allocation after [`Tick::new`]: the graph is stored as CSR.
//!
//! **Per mission state.** Idle, Preflight, Killed: motors off. TakingOff: roll = pitch = 0 (the
//! paper), z_ref on a cosine ramp from the ground to the flight altitude, yaw hold. Hover: each
//! UAV holds the point where Hover began (the same law with g = 1 and no edges) — a lab-safe
//! addition, the paper leaves x–y open. WaypointTracking: each UAV tracks leader + Δ_i on its own
//! (g = 1, no edges, leader velocity/acceleration fed forward). Consensus: the trust-weighted graph
//! law (46). Landing: point hold at the landing-start position and a cosine ramp to the ground,
//! then a reference sinking slowly below it ([`SETTLE_MPS`]); motors off only once the UAV rests
//! on the floor (within [`TOUCHDOWN_M`] of its ground level for [`RESTING_TICKS`] ticks), so the touchdown is the settling speed, not a drop. EmergencyLand: open-loop level descent
//! at each UAV's own `descent_pwm`. The altitude integrator runs only while holding altitude (not on
//! the ramps).
//!
//! **Per-UAV thrust.** Every thrust a UAV gets (take-off, holds, consensus, landing, the open-loop
//! descents) scales from its own [`UavThrust`] (`TickConfig::uav_thrust`, resolved once in
//! [`Tick::new`]; its [`HoldParams`] are the swarm's with that thrust, see [`Tick::hold`]): a mixed
//! swarm's airframes need different hover thrusts.
//!
//! **Invalid measurements.** A UAV whose measurement is flagged invalid or is not finite is
//! never used as valid. For up to `hold_timeout` after its last valid sample it is *Holding*: it
//! keeps its last thrust but levels out (roll = pitch = yaw rate = 0), and its neighbours use its
//! last valid alias and velocity. After that
//! it is *Lost*: its edges are dropped from its neighbours' sums (no NaN can reach them), it gets
//! an open-loop level descent while the swarm is flying, and the mission receives `MocapStale`
//! (which lands the swarm).

use std::sync::Arc;

use flocktime::{Duration, Instant};
use nalgebra::{Vector2, Vector3};

use super::command::{
    attitude_from_accel, cosine_ramp, thrust_pwm, yaw_rate_dps, AltitudeHold, Command,
};
use super::exact::round_u16;
use super::graph::{Csr, GraphSpec};
use super::law::{control, sliding, ErrorAcc, Leader};
use super::params::{ControllerParams, HoldParams, ParamError, TrustParams, UavThrust};
use super::trust::{Kin, TrustPass};
use crate::mission::{Action, Actions, Event, Mission, MissionParams, MissionState};

mod consensus;
mod part;

pub use part::Fork;
use part::{Part, Shared};

/// From this many UAVs a tick with a [`Fork`] ([`Tick::set_fork`]) runs the Consensus passes
/// over two halves at once (below, a second thread costs more than it saves).
pub const PARALLEL_MIN_UAVS: usize = 2048;

/// The Consensus tick runs trust, the neighbour sums and the flight passes one block of this
/// many UAVs at a time, so each block's data stays in the L1/L2 cache from pass to pass (at
/// N = 10,000 a tick touches ≈ 10 MB; the L2 holds 1 MB).
const BLOCK_UAVS: usize = 128;

/// A landing UAV that stays within this height of its ground level… \[m\]
pub const TOUCHDOWN_M: f64 = 0.02;

/// …for this many consecutive ticks (at 200 Hz 0.15 s: twice what it takes to cross the band
/// at the settling speed) rests on the floor: its motors are switched off then, not above the
/// floor (a cut at 5 cm is already a 1 m/s drop). Position only: a mocap velocity is too noisy
/// to tell rest from motion at these speeds.
pub const RESTING_TICKS: u32 = 30;

/// After the landing ramp the height reference keeps sinking below the ground level at this
/// rate, so the UAV settles onto the floor at a walking pace whatever its lag \[m/s\].
pub const SETTLE_MPS: f64 = 0.25;

/// How far below the ground level the settling reference goes at most \[m\].
pub const SETTLE_DEPTH_M: f64 = 0.3;

/// How long a take-off sends zero thrust first (the thrust-lock unlock; at 200 Hz, 40 setpoints,
/// so one reaches the Crazyflie even over a lossy link) \[s\].
pub const THRUST_UNLOCK_S: f64 = 0.2;

/// One UAV's mocap measurement for this tick (world frame, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UavMeasurement {
    /// Position \[m\].
    pub pos_m: Vector3<f64>,
    /// Velocity estimate \[m/s\].
    pub vel_mps: Vector3<f64>,
    /// Yaw \[rad\], counter-clockwise positive.
    pub yaw_rad: f64,
    /// False when occluded or stale.
    pub valid: bool,
}

impl UavMeasurement {
    fn usable(&self) -> bool {
        self.valid
            && self.pos_m.iter().all(|v| v.is_finite())
            && self.vel_mps.iter().all(|v| v.is_finite())
            && self.yaw_rad.is_finite()
    }
}

/// One UAV's radio link health (from the radio thread's statistics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkHealth {
    /// Link quality is acceptable (Step 1).
    pub link_ok: bool,
    /// Battery below threshold.
    pub battery_low: bool,
}

/// Data health of one UAV this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UavStatus {
    /// A valid measurement arrived this tick.
    Fresh,
    /// No valid measurement this tick, but one within the hold timeout: last command repeated.
    Holding,
    /// No valid measurement within the hold timeout (or ever).
    #[default]
    Lost,
}

/// Everything one tick consumes besides the state.
#[derive(Debug, Clone, Copy)]
pub struct TickInputs<'a> {
    /// Per UAV measurement (index = UAV index; missing entries count as invalid).
    pub mocap: &'a [UavMeasurement],
    /// Per UAV link health (missing entries count as link lost).
    pub links: &'a [LinkHealth],
    /// Events of this tick (operator commands, loop overruns, preflight results), in order.
    pub events: &'a [Event],
    /// The leader (static for the paper's tests; moving for waypoint tracking).
    pub leader: Leader,
}

/// Configuration of the tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TickConfig {
    /// Consensus gains and command mapping.
    pub controller: ControllerParams,
    /// Altitude/yaw holds and ramps, with the swarm-wide hover and descent thrust.
    pub hold: HoldParams,
    /// Per-UAV hover and descent thrust (index = UAV index), replacing `hold`'s for that UAV.
    /// Empty: every UAV uses `hold.hover_pwm` and `hold.descent_pwm`. Otherwise one entry per
    /// UAV ([`Tick::new`] refuses another length).
    pub uav_thrust: Vec<UavThrust>,
    /// Trust dynamics.
    pub trust: TrustParams,
    /// Mission timeouts.
    pub mission: MissionParams,
    /// How long a UAV without a valid measurement repeats its last command.
    pub hold_timeout: Duration,
}

impl TickConfig {
    /// Checks the hold, per-UAV thrust and trust parameters (the controller and mission structs
    /// validate in their own constructors; the length of `uav_thrust` is checked by [`Tick::new`],
    /// which knows the number of UAVs).
    pub fn validate(self) -> Result<Self, ParamError> {
        let hold = self.hold.validate()?;
        for (i, t) in self.uav_thrust.iter().enumerate() {
            t.validate(&hold, i)?;
        }
        let trust = self.trust.validate(self.controller.period_s)?;
        Ok(TickConfig {
            hold,
            trust,
            ..self
        })
    }
}

impl Default for TickConfig {
    /// All defaults (every UAV at the default hover thrust); a 100 ms measurement hold.
    fn default() -> Self {
        TickConfig {
            controller: ControllerParams::default(),
            hold: HoldParams::default(),
            uav_thrust: Vec::new(),
            trust: TrustParams::default(),
            mission: MissionParams::default(),
            hold_timeout: Duration::from_millis(100),
        }
    }
}

/// Per UAV fields of the tick record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UavRecord {
    /// Data health this tick.
    pub status: UavStatus,
    /// Position used \[m\] (last valid one when Holding/Lost).
    pub pos_m: Vector3<f64>,
    /// Velocity used \[m/s\].
    pub vel_mps: Vector3<f64>,
    /// Neighbourhood error e_i \[m\] (zero outside the horizontal position loops).
    pub e_m: Vector2<f64>,
    /// Sliding variable r_i \[m/s\].
    pub r_mps: Vector2<f64>,
    /// Desired horizontal acceleration u_i \[m/s²\].
    pub u_mps2: Vector2<f64>,
    /// The command sent.
    pub cmd: Command,
}

/// What one tick did (preallocated; overwritten each tick).
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Tick time.
    pub now: Instant,
    /// Mission state after this tick's events.
    pub state: MissionState,
    /// Per UAV.
    pub uavs: Vec<UavRecord>,
    /// Per edge (CSR order, see [`Tick::csr`]) τ_ij (last computed value).
    pub edge_tau: Vec<f64>,
    /// Per edge d_ij after this tick's update.
    pub edge_d: Vec<f64>,
    /// Mission actions of this tick, in order, for the runtime to carry out.
    pub actions: Actions,
}

/// The mutable state the tick carries between ticks.
#[derive(Debug, Clone, PartialEq)]
pub struct TickState {
    /// The mission state machine.
    pub mission: Mission,
    /// Trust weights d_ij per edge (CSR order).
    pub d: Vec<f64>,
    tau: Vec<f64>,
    alt: Vec<AltitudeHold>,
    last_cmd: Vec<Command>,
    last_meas: Vec<UavMeasurement>,
    last_valid_at: Vec<Option<Instant>>,
    hold_xy: Vec<Vector2<f64>>,
    ground_z: Vec<f64>,
    land_z: Vec<f64>,
    /// Per UAV: consecutive landing ticks it has rested on the floor.
    resting: Vec<u32>,
    /// Per UAV: its go-to, while one runs (out of the formation until the state changes).
    goto: Vec<Option<GoToRamp>>,
    /// Some `goto` entry is set (kept exact, so the per-tick scans run only while one is).
    any_goto: bool,
    last_tick: Option<Instant>,
    link_lost: bool,
    battery_low: bool,
    stale: bool,
}

/// One UAV's go-to: a cosine ramp from where it was to the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoToRamp {
    /// Start, m.
    pub from_m: Vector3<f64>,
    /// Target, m.
    pub to_m: Vector3<f64>,
    /// Time flown so far, s.
    pub elapsed_s: f64,
    /// Ramp duration, s.
    pub duration_s: f64,
    /// The mission state it was started in (a change ends it).
    pub state: MissionState,
}

impl GoToRamp {
    /// The reference after `elapsed_s`: point (m), velocity (m/s), acceleration (m/s²) of the
    /// cosine ramp s(x) = (1 − cos πx)/2, x = t/T (velocity and acceleration are fed forward).
    pub fn reference(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let d = self.to_m - self.from_m;
        let t = self.duration_s;
        if t <= 0.0 || self.elapsed_s >= t {
            return (self.to_m, Vector3::zeros(), Vector3::zeros());
        }
        let x = (self.elapsed_s / t).clamp(0.0, 1.0);
        let pi = std::f64::consts::PI;
        let s = 0.5 - 0.5 * (pi * x).cos();
        let ds = 0.5 * pi * (pi * x).sin() / t;
        let dds = 0.5 * pi * pi * (pi * x).cos() / (t * t);
        (self.from_m + d * s, d * ds, d * dds)
    }
}

impl TickState {
    /// Per UAV its go-to, while one runs.
    pub fn goto(&self) -> &[Option<GoToRamp>] {
        &self.goto
    }

    /// Per UAV the ground level captured at its last take-off \[m\].
    pub fn ground_z(&self) -> &[f64] {
        &self.ground_z
    }

    /// Fresh state for `n` UAVs and `edges` edges, mission Idle at `now`.
    pub fn new(n: usize, edges: usize, mission: MissionParams, now: Instant) -> Self {
        TickState {
            mission: Mission::new(mission, now),
            d: vec![1.0; edges],
            tau: vec![1.0; edges],
            alt: vec![AltitudeHold::default(); n],
            last_cmd: vec![Command::OFF; n],
            last_meas: vec![UavMeasurement::default(); n],
            last_valid_at: vec![None; n],
            hold_xy: vec![Vector2::zeros(); n],
            ground_z: vec![0.0; n],
            land_z: vec![0.0; n],
            resting: vec![0; n],
            goto: vec![None; n],
            any_goto: false,
            last_tick: None,
            link_lost: false,
            battery_low: false,
            stale: false,
        }
    }
}

/// The tick stage: configuration, the CSR graph, and preallocated scratch and outputs.
#[derive(Debug, Clone)]
pub struct Tick {
    cfg: TickConfig,
    /// Per UAV its own hover and descent thrust (its holds: `cfg.hold` with these).
    thrusts: Vec<UavThrust>,
    csr: Csr,
    pinning: Vec<f64>,
    offsets_m: Vec<Vector2<f64>>,
    /// Per UAV the alias and velocity used this tick.
    kin: Vec<Kin>,
    status: Vec<UavStatus>,
    commands: Vec<Command>,
    /// Per UAV its consensus sums e_i, ė_i this tick (`None`: not computed), scratch of
    /// [`Tick::fly`].
    consensus_acc: Vec<Option<ErrorAcc>>,
    /// Per UAV the altitude hold's a_z this tick (`None`: not flown), scratch of the Consensus
    /// fast path (`tick/consensus.rs`).
    a_z: Vec<Option<f64>>,
    /// Per-edge scratch of the trust update (the second for a second half run at once).
    trust: TrustPass,
    trust2: TrustPass,
    /// Runs two halves at once (the runtime's threads), from [`PARALLEL_MIN_UAVS`] UAVs.
    fork: Option<Arc<dyn Fork>>,
    record: TickRecord,
}

/// The result of one tick, borrowed from the [`Tick`].
#[derive(Debug, Clone, Copy)]
pub struct TickOutput<'a> {
    /// One command per UAV.
    pub commands: &'a [Command],
    /// The record of this tick.
    pub record: &'a TickRecord,
}

/// Which horizontal law a flying state uses.
#[derive(Clone, Copy, PartialEq)]
enum Horizontal {
    Level,
    HoldPoint,
    Waypoint,
    Consensus,
}

impl Tick {
    /// A tick for `graph` with `cfg` (validated). Allocates everything it will use.
    pub fn new(graph: &GraphSpec, cfg: TickConfig) -> Result<Self, ParamError> {
        let cfg = cfg.validate()?;
        let n = graph.len();
        let thrusts = match cfg.uav_thrust.len() {
            0 => vec![cfg.hold.thrust(); n],
            len if len == n => cfg.uav_thrust.clone(),
            got => {
                return Err(ParamError::DimensionMismatch {
                    field: "uav_thrust",
                    expected: n,
                    got,
                })
            }
        };
        let csr = Csr::new(graph, cfg.trust.theta_m, &cfg.trust.theta_overrides);
        let m = csr.edge_count();
        // The trust scratch holds the largest block's edges.
        let mut block_edges = 0;
        let mut lo = 0;
        while lo < n {
            let hi = (lo + BLOCK_UAVS).min(n);
            block_edges = block_edges.max(csr.row(hi - 1).end - csr.row(lo).start);
            lo = hi;
        }
        Ok(Tick {
            thrusts,
            csr,
            pinning: graph.pinning().to_vec(),
            offsets_m: graph.offsets_m().to_vec(),
            kin: vec![Kin::default(); n],
            status: vec![UavStatus::Lost; n],
            commands: vec![Command::OFF; n],
            consensus_acc: vec![None; n],
            a_z: vec![None; n],
            trust: TrustPass::new(block_edges),
            trust2: TrustPass::new(block_edges),
            fork: None,
            record: TickRecord {
                now: Instant::ZERO,
                state: MissionState::Idle,
                uavs: vec![UavRecord::default(); n],
                edge_tau: vec![1.0; m],
                edge_d: vec![1.0; m],
                actions: Actions::new(),
            },
            cfg,
        })
    }

    /// Run the Consensus passes over two halves of the swarm at once through `fork` when it has
    /// at least [`PARALLEL_MIN_UAVS`] UAVs (the same bits as one pass; `None`: one pass).
    pub fn set_fork(&mut self, fork: Option<Arc<dyn Fork>>) {
        self.fork = fork;
    }

    /// A matching fresh state (mission Idle at `now`).
    pub fn new_state(&self, now: Instant) -> TickState {
        TickState::new(
            self.pinning.len(),
            self.csr.edge_count(),
            self.cfg.mission,
            now,
        )
    }

    /// The output of the latest [`Tick::step`] (commands and record), borrowed again.
    pub fn last_output(&self) -> TickOutput<'_> {
        TickOutput {
            commands: &self.commands,
            record: &self.record,
        }
    }

    /// Per UAV the formation offset Δ_i from the leader \[m\] (its slot is leader + Δ_i).
    pub fn offsets_m(&self) -> &[Vector2<f64>] {
        &self.offsets_m
    }

    /// The graph in CSR form (edge order of the record's per-edge fields).
    pub fn csr(&self) -> &Csr {
        &self.csr
    }

    /// The configuration.
    pub fn config(&self) -> &TickConfig {
        &self.cfg
    }

    /// UAV `i`'s holds: the configured ones with its own hover and descent thrust.
    pub fn hold(&self, i: usize) -> Option<HoldParams> {
        self.thrusts.get(i).map(|&t| self.cfg.hold.with_thrust(t))
    }

    /// Number of UAVs.
    pub fn len(&self) -> usize {
        self.pinning.len()
    }

    /// Never true.
    pub fn is_empty(&self) -> bool {
        self.pinning.is_empty()
    }

    /// One tick. See the module docs.
    pub fn step(
        &mut self,
        now: Instant,
        inp: &TickInputs<'_>,
        st: &mut TickState,
    ) -> TickOutput<'_> {
        let period = self.cfg.controller.period_s;
        let dt = match st.last_tick {
            Some(t) => (now - t).as_secs_f64().clamp(0.0, 4.0 * period),
            None => period,
        };
        st.last_tick = Some(now);
        self.update_health(now, inp.mocap, st);
        let actions = self.run_mission(now, inp, st);
        let state = st.mission.state();
        // A go-to lasts until the swarm's state changes: the UAV then rejoins the formation.
        if st.any_goto {
            let mut any = false;
            for g in st.goto.iter_mut() {
                if g.is_some_and(|g| g.state != state) {
                    *g = None;
                }
                any |= g.is_some();
            }
            st.any_goto = any;
        }
        let t_in = (now - st.mission.entered_at()).as_secs_f64();
        // Trust runs in Consensus only (in `fly`); it also writes the record's τ and d (else
        // copied below).
        let trust_now = state == MissionState::Consensus && self.cfg.trust.enabled;
        // True when the flight code already wrote the record's per-UAV fields below.
        let recorded = match state {
            MissionState::Idle | MissionState::Preflight | MissionState::Killed => {
                self.all_off(st);
                false
            }
            MissionState::EmergencyLand => {
                self.all_descend(st);
                false
            }
            MissionState::TakingOff => self.fly(Horizontal::Level, t_in, dt, &inp.leader, st),
            MissionState::Hover | MissionState::Landing => {
                self.fly(Horizontal::HoldPoint, t_in, dt, &inp.leader, st)
            }
            MissionState::WaypointTracking => {
                self.fly(Horizontal::Waypoint, t_in, dt, &inp.leader, st)
            }
            MissionState::Consensus => self.fly(Horizontal::Consensus, t_in, dt, &inp.leader, st),
        };
        // The record's per-UAV health, measurement and command in one pass.
        if !recorded {
            self.record_uavs(st);
        }
        self.record.now = now;
        self.record.state = state;
        self.record.actions = actions;
        if !trust_now {
            self.record.edge_tau.copy_from_slice(&st.tau);
            self.record.edge_d.copy_from_slice(&st.d);
        }
        TickOutput {
            commands: &self.commands,
            record: &self.record,
        }
    }

    /// Step 2 (part): per-UAV data health, aliases and velocities used this tick.
    fn update_health(&mut self, now: Instant, mocap: &[UavMeasurement], st: &mut TickState) {
        let hold = self.cfg.hold_timeout;
        for (i, ((status, kin), off)) in self
            .status
            .iter_mut()
            .zip(self.kin.iter_mut())
            .zip(self.offsets_m.iter())
            .enumerate()
        {
            let (Some(last), Some(valid_at)) =
                (st.last_meas.get_mut(i), st.last_valid_at.get_mut(i))
            else {
                continue;
            };
            // The alias and velocity from the value, not from `last` just stored: reading the
            // stored measurement back across its store halves stalled store-to-load forwarding.
            let used = match mocap.get(i) {
                Some(m) if m.usable() => {
                    *last = *m;
                    *valid_at = Some(now);
                    *status = UavStatus::Fresh;
                    m
                }
                _ => {
                    *status = match *valid_at {
                        Some(t) if now - t <= hold => UavStatus::Holding,
                        _ => UavStatus::Lost,
                    };
                    &*last
                }
            };
            *kin = Kin {
                xa: used.pos_m.xy() - off,
                vel: used.vel_mps.xy(),
                usable: *status != UavStatus::Lost,
            };
        }
    }

    /// Steps 1, 6, 7: derived fault events, operator events, mission transitions and their
    /// effects on the controller state.
    fn run_mission(&mut self, now: Instant, inp: &TickInputs<'_>, st: &mut TickState) -> Actions {
        let mut actions = Actions::new();
        let n = self.len();
        let link_lost = (0..n).any(|i| !inp.links.get(i).is_some_and(|l| l.link_ok));
        let battery_low = inp.links.iter().take(n).any(|l| l.battery_low);
        let stale = self.status.contains(&UavStatus::Lost);
        // Every UAV rested on the floor (motors off) in the last tick: the landing is over.
        let landed = st.mission.state() == MissionState::Landing
            && !st.resting.is_empty()
            && st.resting.iter().all(|&r| r >= RESTING_TICKS);
        let mut derived = [Event::Tick; 4];
        let mut nd = 0;
        let mut push = |e: Event| {
            if let Some(slot) = derived.get_mut(nd) {
                *slot = e;
                nd += 1;
            }
        };
        if link_lost != st.link_lost {
            push(if link_lost {
                Event::LinkLost
            } else {
                Event::LinkRestored
            });
        }
        if battery_low && !st.battery_low {
            push(Event::BatteryLow);
        }
        if stale != st.stale {
            push(if stale {
                Event::MocapStale
            } else {
                Event::MocapFresh
            });
        }
        if landed {
            push(Event::Landed);
        }
        st.link_lost = link_lost;
        st.battery_low = battery_low;
        st.stale = stale;
        let events = inp
            .events
            .iter()
            .chain(derived.iter().take(nd))
            .chain(std::iter::once(&Event::Tick));
        for &ev in events {
            let (_, acts) = st.mission.step(now, ev);
            for a in acts.iter() {
                self.apply(a, st);
            }
            actions.extend(&acts);
        }
        actions
    }

    fn apply(&mut self, a: Action, st: &mut TickState) {
        match a {
            Action::ResetTrust => {
                st.d.fill(1.0);
                st.tau.fill(1.0);
            }
            Action::StartTakeoff => {
                for (i, alt) in st.alt.iter_mut().enumerate() {
                    *alt = AltitudeHold::default();
                    if let (Some(g), Some(m)) = (st.ground_z.get_mut(i), st.last_meas.get(i)) {
                        *g = m.pos_m.z.min(self.cfg.hold.altitude_m);
                    }
                }
            }
            Action::SetOffset { uav, offset_mm } => {
                if let Some(o) = self.offsets_m.get_mut(usize::from(uav)) {
                    let [x, y] = offset_mm.map(|v| f64::from(v) / 1000.0);
                    *o = Vector2::new(x, y);
                }
            }
            Action::GoTo {
                uav,
                pos_mm,
                duration_ms,
            } => {
                let i = usize::from(uav);
                let state = st.mission.state();
                if let (Some(slot), Some(m)) = (st.goto.get_mut(i), st.last_meas.get(i)) {
                    let [x, y, z] = pos_mm.map(|v| f64::from(v) / 1000.0);
                    *slot = Some(GoToRamp {
                        from_m: m.pos_m,
                        to_m: Vector3::new(x, y, z),
                        elapsed_s: 0.0,
                        duration_s: f64::from(duration_ms) / 1000.0,
                        state,
                    });
                    st.any_goto = true;
                }
            }
            Action::HoldPosition | Action::StartLanding => {
                for ((h, z), m) in st
                    .hold_xy
                    .iter_mut()
                    .zip(st.land_z.iter_mut())
                    .zip(st.last_meas.iter())
                {
                    *h = m.pos_m.xy();
                    *z = m.pos_m.z;
                }
                st.resting.fill(0);
            }
            _ => {}
        }
    }

    fn all_off(&mut self, st: &mut TickState) {
        self.commands.fill(Command::OFF);
        for (rec, alt) in self.record.uavs.iter_mut().zip(st.alt.iter_mut()) {
            rec.e_m = Vector2::zeros();
            rec.r_mps = Vector2::zeros();
            rec.u_mps2 = Vector2::zeros();
            *alt = AltitudeHold::default();
        }
    }

    /// The open-loop level descent at `hold.descent_pwm`.
    /// The command of a UAV that is not flown this tick, `None` for a Fresh one. Holding: keep
    /// the thrust of `last` but level out (a held tilt would keep accelerating the UAV blind for
    /// the whole hold timeout). Lost: descend, its e, r and u zeroed in `rec`.
    fn unflown_cmd(
        status: UavStatus,
        hp: &HoldParams,
        last: Option<Command>,
        rec: &mut UavRecord,
    ) -> Option<Command> {
        match status {
            UavStatus::Holding => {
                let last = last.unwrap_or_else(|| Self::descend_cmd(hp));
                Some(Command {
                    roll_deg: 0.0,
                    pitch_deg: 0.0,
                    yaw_rate_dps: 0.0,
                    ..last
                })
            }
            UavStatus::Lost => {
                rec.e_m = Vector2::zeros();
                rec.r_mps = Vector2::zeros();
                rec.u_mps2 = Vector2::zeros();
                Some(Self::descend_cmd(hp))
            }
            UavStatus::Fresh => None,
        }
    }

    fn descend_cmd(hold: &HoldParams) -> Command {
        Command {
            roll_deg: 0.0,
            pitch_deg: 0.0,
            yaw_rate_dps: 0.0,
            thrust_pwm: round_u16(hold.descent_pwm),
        }
    }

    fn all_descend(&mut self, _st: &mut TickState) {
        for (c, &thrust) in self.commands.iter_mut().zip(&self.thrusts) {
            *c = Self::descend_cmd(&self.cfg.hold.with_thrust(thrust));
        }
        for rec in self.record.uavs.iter_mut() {
            rec.e_m = Vector2::zeros();
            rec.r_mps = Vector2::zeros();
            rec.u_mps2 = Vector2::zeros();
        }
    }

    /// Step 4 for the flying states.
    /// The record's per-UAV health, measurement and command, and each UAV's last command.
    fn record_uavs(&mut self, st: &mut TickState) {
        let uavs = self.status.iter().zip(st.last_meas.iter());
        let records = self.record.uavs.iter_mut().zip(st.last_cmd.iter_mut());
        for ((c, (status, meas)), (rec, last)) in self.commands.iter().zip(uavs).zip(records) {
            *last = *c;
            rec.cmd = *c;
            rec.status = *status;
            rec.pos_m = meas.pos_m;
            rec.vel_mps = meas.vel_mps;
        }
    }

    /// Step 4 for every UAV; true when it also wrote the record's per-UAV fields
    /// ([`Self::record_uavs`]'s work, done in the Consensus fast path's last pass).
    fn fly(
        &mut self,
        mode: Horizontal,
        t_in: f64,
        dt: f64,
        leader: &Leader,
        st: &mut TickState,
    ) -> bool {
        let cp = self.cfg.controller;
        let landing = st.mission.state() == MissionState::Landing;
        // Go-to checks only when some UAV is on a go-to (rare).
        let any_goto = st.any_goto;
        if mode == Horizontal::Consensus {
            let fast = !landing && !any_goto;
            // Per block: trust, then the neighbour sums (a loop of gathers, apart from the long
            // per-UAV chain below), then in the steady state the same per-UAV arithmetic as below
            // in short passes. Each block's rows read only the aliases of others (set before)
            // and their own edges, so the blocks give what whole passes would, in any order,
            // and two halves can run at once (`part`).
            let n = self.len();
            let sh = Shared {
                cfg: &self.cfg,
                csr: &self.csr,
                kin: &self.kin,
                status: &self.status,
                thrusts: &self.thrusts,
                pinning: &self.pinning,
                meas: &st.last_meas,
                goto: &st.goto,
                any_goto,
                dt,
                leader: *leader,
                fly: fast,
            };
            let mut whole = Part {
                rows: 0..n,
                edge0: 0,
                scratch: &mut self.trust,
                tau: &mut st.tau,
                d: &mut st.d,
                rec_tau: &mut self.record.edge_tau,
                rec_d: &mut self.record.edge_d,
                acc: &mut self.consensus_acc,
                cmds: &mut self.commands,
                recs: &mut self.record.uavs,
                a_z: &mut self.a_z,
                lasts: &mut st.last_cmd,
                alts: &mut st.alt,
                restings: &mut st.resting,
            };
            match self.fork.as_deref().filter(|_| n >= PARALLEL_MIN_UAVS) {
                Some(fork) => {
                    // Halves on a block boundary.
                    let mid = (n / 2).div_ceil(BLOCK_UAVS) * BLOCK_UAVS;
                    let edge_mid = self.csr.row(mid).start;
                    match whole.split(mid, edge_mid, &mut self.trust2) {
                        (mut a, Some(mut b)) => fork.join(&mut || a.run(&sh), &mut || b.run(&sh)),
                        (mut whole, None) => whole.run(&sh),
                    }
                }
                None => whole.run(&sh),
            }
            if fast {
                return true;
            }
        }
        for i in 0..self.len() {
            let status = self.status.get(i).copied().unwrap_or(UavStatus::Lost);
            let (Some(cmd), Some(rec), Some(&thrust)) = (
                self.commands.get_mut(i),
                self.record.uavs.get_mut(i),
                self.thrusts.get(i),
            ) else {
                continue;
            };
            let hp = &self.cfg.hold.with_thrust(thrust);
            if let Some(c) = Self::unflown_cmd(status, hp, st.last_cmd.get(i).copied(), rec) {
                *cmd = c;
                continue;
            }
            let (
                Some(m),
                Some(&Kin {
                    xa: xa_i, vel: v_i, ..
                }),
            ) = (st.last_meas.get(i), self.kin.get(i))
            else {
                continue;
            };
            // A go-to: this UAV follows its ramp point (horizontally and in height).
            let goto = match st.goto.get_mut(i).filter(|_| any_goto) {
                Some(Some(g)) if !landing => {
                    g.elapsed_s += dt;
                    Some(g.reference())
                }
                _ => None,
            };
            // Horizontal: e, ė (18)/(19), r (25), u (46).
            let mut acc = ErrorAcc::default();
            let mut lead = *leader;
            match mode {
                _ if goto.is_some() && mode != Horizontal::Level => {
                    let (p, v, a) = goto.unwrap_or_default();
                    let reference = Leader {
                        pos_m: p.xy(),
                        vel_mps: v.xy(),
                        acc_mps2: a.xy(),
                    };
                    acc.add_leader(1.0, m.pos_m.xy(), v_i, &reference);
                    lead = reference;
                }
                Horizontal::Level => {}
                Horizontal::HoldPoint => {
                    let hold = Leader::fixed(st.hold_xy.get(i).copied().unwrap_or_default());
                    acc.add_leader(1.0, m.pos_m.xy(), v_i, &hold);
                    lead = hold;
                }
                Horizontal::Waypoint => acc.add_leader(1.0, xa_i, v_i, leader),
                Horizontal::Consensus => match self.consensus_acc.get(i) {
                    Some(&Some(sums)) => acc = sums,
                    _ => continue,
                },
            }
            let (r, u) = if mode == Horizontal::Level {
                (Vector2::zeros(), Vector2::zeros())
            } else {
                let r = sliding(&acc, cp.lambda_per_s);
                (r, control(&cp.k, r, cp.lambda_per_s, v_i, &lead))
            };
            let (roll_deg, pitch_deg) =
                attitude_from_accel(u, m.yaw_rad, cp.convention, cp.tilt_limit_deg);
            // Vertical: take-off ramp, hold, or landing ramp.
            let ground = st.ground_z.get(i).copied().unwrap_or(0.0);
            let z_ref = if landing {
                let z0 = st.land_z.get(i).copied().unwrap_or(0.0);
                let settle_m = (SETTLE_MPS * (t_in - hp.landing_ramp_s)).clamp(0.0, SETTLE_DEPTH_M);
                cosine_ramp(t_in, 0.0, hp.landing_ramp_s, z0, ground) - settle_m
            } else if let Some((p, _, _)) = goto.filter(|_| mode != Horizontal::Level) {
                p.z
            } else if mode == Horizontal::Level {
                let g = st.ground_z.get(i).copied().unwrap_or(0.0);
                cosine_ramp(
                    t_in,
                    hp.takeoff_ramp_start_s,
                    hp.takeoff_ramp_end_s,
                    g,
                    hp.altitude_m,
                )
            } else {
                hp.altitude_m
            };
            let Some(alt) = st.alt.get_mut(i) else {
                continue;
            };
            // Integrate only while holding altitude (not during the ramps, where the lag would wind it up).
            let ramping = any_goto
                && st
                    .goto
                    .get(i)
                    .copied()
                    .flatten()
                    .is_some_and(|g| g.elapsed_s < g.duration_s);
            let integrate = !landing && mode != Horizontal::Level && !ramping;
            let a_z = alt.accel(hp, z_ref, m.pos_m.z, m.vel_mps.z, dt, integrate);
            let rests = landing && t_in >= hp.landing_ramp_s && m.pos_m.z <= ground + TOUCHDOWN_M;
            let resting = match st.resting.get_mut(i) {
                Some(r) => {
                    // Latched: once switched off it stays off (noise must not restart it).
                    *r = if *r >= RESTING_TICKS {
                        *r
                    } else if rests {
                        *r + 1
                    } else {
                        0
                    };
                    *r
                }
                None => 0,
            };
            let thrust = if landing && resting >= RESTING_TICKS {
                0
            } else if mode == Horizontal::Level && t_in < THRUST_UNLOCK_S {
                // The first ticks of a take-off send zero thrust: the Crazyflie's thrust lock
                // opens only on a zero-thrust setpoint, which must arrive before any thrust.
                0
            } else {
                thrust_pwm(hp, a_z, roll_deg, pitch_deg)
            };
            *cmd = Command {
                roll_deg,
                pitch_deg,
                yaw_rate_dps: yaw_rate_dps(hp, m.yaw_rad),
                thrust_pwm: thrust,
            };
            rec.e_m = acc.e;
            rec.r_mps = r;
            rec.u_mps2 = u;
        }
        false
    }
}
