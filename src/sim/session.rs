//! A simulated lab session: the world (emulated Crazyflies on emulated dongles, fake Vicon) and
//! the live daemon flying it in lock-step simulated time, as `flockd sim` runs them — plus what a
//! lab does between flights: the daemon quits (its process ends: nothing more goes out on the
//! radio, the Crazyflies keep running their firmware) and a new daemon is started on the same
//! dongles and the same, not rebooted, Crazyflies. Tests and benches drive it; `flockd sim`
//! uses [`build`].

use std::sync::Arc;

use flocktime::{Clock, Instant, SimClock};
use radio::dongle::{Crazyradio, EmulatedCrazyradio};
use radio::uri::{DongleSelector, Uri};

use super::world::{World, WorldError};
use crate::config::Config;
use crate::record::RecordError;
use crate::runtime::lockstep::{LockStep, Stepped};
use crate::runtime::RuntimeError;
use crate::runtime::{Daemon, DaemonOptions, OperatorPort};

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The world could not be built.
    #[error("world: {0}")]
    World(#[from] WorldError),
    /// The daemon could not be built.
    #[error("daemon: {0}")]
    Daemon(#[from] RuntimeError),
    /// The run folder could not be written.
    #[error("recording: {0}")]
    Record(#[from] RecordError),
    /// The mocap input (a replayed capture) could not be opened.
    #[error("mocap: {0}")]
    Mocap(String),
}

/// The config the simulator flies: `c` with every robot that has no `radio://` URI moved onto
/// one virtual Crazyradio 2.0 (the first dongle index no robot uses), channel 80 at 2M, address
/// `E7E7E7E7` + its number — the simulated world has dongles, not sockets.
pub fn sim_config(c: &Config) -> Config {
    let mut s = c.clone();
    let used: Vec<DongleSelector> = s
        .robots
        .iter()
        .filter_map(|r| match &r.uri {
            Uri::Radio(u) => Some(u.dongle),
            _ => None,
        })
        .collect();
    let virt = (0..=u8::MAX)
        .find(|i| !used.contains(&DongleSelector::Index(*i)))
        .unwrap_or(u8::MAX);
    for (i, r) in s.robots.iter_mut().enumerate() {
        if matches!(r.uri, Uri::Radio(_)) {
            continue;
        }
        let id = u8::try_from(i + 1).unwrap_or(u8::MAX);
        if let Ok(u) = Uri::parse(&format!("radio://{virt}/80/2M/E7E7E7E7{id:02X}")) {
            r.uri = u;
        }
    }
    s
}

/// A world, the daemon built on its dongles, the daemon's clock, each lane's clock and selector.
pub type Built = (
    World,
    Daemon<EmulatedCrazyradio>,
    SimClock,
    Vec<SimClock>,
    Vec<DongleSelector>,
);

/// The world for `c` (robots without a `radio://` URI moved onto a virtual dongle) and a daemon
/// built on its emulated dongles with `opts`, both at simulated time zero.
pub fn build(
    c: &Config,
    seed: u64,
    mission_start: Instant,
    opts: &DaemonOptions,
) -> Result<Built, SimError> {
    let sc = sim_config(c);
    let mut world = World::new(&sc, seed, mission_start)?;
    let clock = SimClock::new();
    let mut lane_clocks = Vec::new();
    let mut selectors = Vec::new();
    let mut dongles = Vec::new();
    for (sel, radio, lane_clock) in world.take_dongles() {
        let Some(sel) = sel else { continue };
        // A spare is no lane of its own (it waits in its primary's lane, on that lane's clock).
        if !sc.radio.dongle(&sel).is_some_and(|d| d.spare_for.is_some()) {
            lane_clocks.push(lane_clock.clone());
            selectors.push(sel);
        }
        dongles.push((sel, radio, Arc::new(lane_clock) as Arc<dyn Clock>));
    }
    let d = Daemon::build_with_lane_clocks(&sc, Arc::new(clock.clone()), dongles, None, opts)?;
    Ok((world, d, clock, lane_clocks, selectors))
}

/// A world with a daemon that can be quit and started again.
pub struct Session {
    config: Config,
    opts: DaemonOptions,
    /// The simulated world.
    pub world: World,
    /// The running daemon, stepped in lock-step (`None` between a quit and the next start).
    pub daemon: Option<LockStep<EmulatedCrazyradio>>,
    /// The dongles of a daemon that quit, ready for the next one.
    parked: Vec<(Crazyradio<EmulatedCrazyradio>, SimClock)>,
    /// Each lane's dongle selector, in lane order.
    selectors: Vec<DongleSelector>,
    /// Each lane's clock, in lane order.
    lane_clocks: Vec<SimClock>,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("now", &self.world.now())
            .field("daemon", &self.daemon.is_some())
            .finish()
    }
}

impl Session {
    /// The world for `c` with RNG `seed` and a daemon started at time zero with `opts`.
    pub fn new(c: &Config, seed: u64, opts: DaemonOptions) -> Result<Self, SimError> {
        let (mut world, daemon, clock, lanes, selectors) = build(c, seed, Instant::ZERO, &opts)?;
        let ls = LockStep::new(daemon, clock, lanes.clone())?;
        world.connect_mocap(ls.mocap_ports());
        Ok(Session {
            config: sim_config(c),
            opts,
            world,
            daemon: Some(ls),
            parked: Vec::new(),
            selectors,
            lane_clocks: lanes,
        })
    }

    /// The current simulated time.
    pub fn now(&self) -> Instant {
        self.world.now()
    }

    /// The running daemon's operator port.
    pub fn operator(&self) -> Option<OperatorPort> {
        self.daemon.as_ref().map(LockStep::operator)
    }

    /// One step of the earliest participant before `until` (the world, the control shell or a
    /// lane; [`LockStep::step_once`]); without a daemon, the world up to `until`.
    pub fn step_once(&mut self, until: Instant) -> Stepped {
        match self.daemon.as_mut() {
            Some(ls) => {
                let who = ls.step_once(until, &mut self.world);
                if who == Stepped::Reached {
                    // As `run_until`: the world's own step at exactly `until`.
                    self.world.advance_to(until);
                }
                who
            }
            None => {
                self.world.advance_to(until);
                Stepped::Reached
            }
        }
    }

    /// Run until `until`: the world and, if one runs, the daemon.
    pub fn run_until(&mut self, until: Instant) {
        if let Some(ls) = self.daemon.as_mut() {
            ls.run_until(until, &mut self.world);
        }
        // The world's own step at exactly `until` (the executor stops before it; the world goes
        // first at a tie, so this is the order the executor would have used).
        self.world.advance_to(until);
    }

    /// The daemon's process is stopped (SIGSTOP) until `until`: the world runs on (the
    /// Crazyflies hear nothing, Vicon keeps sending), then the daemon resumes where it stopped,
    /// its deadlines all in the past.
    pub fn freeze_daemon_until(&mut self, until: Instant) {
        self.world.advance_to(until);
        if let Some(ls) = self.daemon.as_mut() {
            ls.suspend_until(until);
        }
    }

    /// Run in steps of `step` until `pred` holds or `until`; returns when it held.
    pub fn run_while_not(
        &mut self,
        until: Instant,
        step: flocktime::Duration,
        mut pred: impl FnMut(&Self) -> bool,
    ) -> Option<Instant> {
        while self.now() < until {
            if pred(self) {
                return Some(self.now());
            }
            let next = (self.now() + step).min(until);
            self.run_until(next);
        }
        pred(self).then(|| self.now())
    }

    /// The daemon's process ends now: from this instant nothing more reaches the radio. Its
    /// dongles are kept for [`Self::start`].
    pub fn stop(&mut self) {
        let Some(ls) = self.daemon.take() else { return };
        for (shell, clock) in ls.radios.into_iter().zip(self.lane_clocks.iter()) {
            let radio = shell.into_core().into_lane().into_radio();
            self.parked.push((radio, clock.clone()));
        }
    }

    /// Start a new daemon on the same dongles and Crazyflies (not rebooted), its clock at the
    /// world's time.
    pub fn start(&mut self) -> Result<(), SimError> {
        if self.daemon.is_some() {
            return Ok(());
        }
        let clock = SimClock::new();
        clock.set(self.world.now());
        let mut dongles = Vec::new();
        for ((radio, lane_clock), sel) in std::mem::take(&mut self.parked)
            .into_iter()
            .zip(self.selectors.iter().copied())
        {
            lane_clock.set(self.world.now());
            dongles.push((sel, radio, Arc::new(lane_clock) as Arc<dyn Clock>));
        }
        let opts = DaemonOptions {
            script_start: None,
            ..self.opts.clone()
        };
        let d = Daemon::build_with_lane_clocks(
            &self.config,
            Arc::new(clock.clone()),
            dongles,
            None,
            &opts,
        )?;
        let ls = LockStep::new(d, clock, self.lane_clocks.clone())?;
        self.world.connect_mocap(ls.mocap_ports());
        self.daemon = Some(ls);
        Ok(())
    }

    /// The config the session flies (robots on the world's dongles).
    pub fn config(&self) -> &Config {
        &self.config
    }
}
