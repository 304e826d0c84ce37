//! Emulated seams for running the real daemon threads without hardware (`flockd run
//! --emulated`, the tmux key test, the latency bench): one emulated Crazyradio 2.0 per dongle
//! the config names, an emulated Crazyflie (`cfsim`: nRF51 link layer and CRTP services, so the
//! connect handshake and TOCs work) per robot on it, and [`StandingMocap`], a mocap source that
//! reports every robot standing at its initial position (with a sub-millimetre dither so the
//! frozen-body check stays quiet) at a fixed rate, paced by the host clock. Each emulated
//! Crazyflie is a [`StandCf`]: its firmware runs on the host's clock (supervisor, commander
//! watchdog, log blocks: battery and supervisor telemetry come as from a real one, and preflight
//! needs them), its airframe is clamped to a test stand at its initial position, so it does not
//! fly: this exercises threads, keys, failsafes and timing, not flight (that is `flockd sim`).

use cfsim::nrf::Nrf51;
use cfsim::{CfConfig, EmulatedCrazyflie};
use flocktime::{Clock, Duration, Instant, SimClock, SystemClock};
use nalgebra::Vector3;
use radio::dongle::{
    AirFrame, AirPeer, AirReply, Crazyradio, DongleModel, DriverConfig, EmulatedCrazyradio,
    LinkModel, RateCode,
};
use radio::uri::{DongleSelector, Uri};

use super::RuntimeError;
use crate::config::Config;

/// One emulated CR2 per dongle the robots use, each with a safelink Crazyflie per robot, opened.
pub fn emulated_dongles(
    c: &Config,
    seed: u64,
) -> Result<Vec<(DongleSelector, Crazyradio<EmulatedCrazyradio>)>, RuntimeError> {
    emulated_radios(c, seed)
        .into_iter()
        .map(|(sel, emu)| {
            Crazyradio::open(emu, DriverConfig::default())
                .map(|r| (sel, r))
                .map_err(|e| RuntimeError::Dongle(sel.to_string(), e))
        })
        .collect()
}

/// The same dongles, not yet opened (a bench wraps them to timestamp USB transfers).
pub fn emulated_radios(c: &Config, seed: u64) -> Vec<(DongleSelector, EmulatedCrazyradio)> {
    let mut out: Vec<(DongleSelector, EmulatedCrazyradio)> = Vec::new();
    // Every Crazyflie boots now, on one host time line.
    let host = SystemClock::new();
    // A radio node's robots have their dongles on that node.
    for r in c.robots.iter().filter(|r| r.node.is_none()) {
        let Uri::Radio(u) = &r.uri else { continue };
        let k = match out.iter().position(|(s, _)| *s == u.dongle) {
            Some(k) => k,
            None => {
                let emu = EmulatedCrazyradio::new(
                    DongleModel::CR2_LATEST,
                    SimClock::new(),
                    seed + out.len() as u64,
                );
                out.push((u.dongle, emu));
                out.len() - 1
            }
        };
        let rate = RateCode::from(u.rate);
        if let Some((_, emu)) = out.get_mut(k) {
            let address = u.address.bytes();
            let p = r.initial_position_m;
            let stand_m = Vector3::new(p.x, p.y, p.z);
            let cf = EmulatedCrazyflie::new(
                CfConfig {
                    address: address
                        .iter()
                        .fold(0u64, |acc, b| (acc << 8) | u64::from(*b)),
                    start_pos_m: r.initial_position_m,
                    ..CfConfig::default()
                },
                Instant::ZERO,
            );
            emu.add_peer(
                Box::new(StandCf {
                    nrf: Nrf51::new(cf, u.channel.get(), rate, address),
                    host: host.clone(),
                    stand_m,
                    stepped: Instant::ZERO,
                }),
                LinkModel::PERFECT,
            );
        }
    }
    out
}

/// Most firmware time one frame catches up; a longer silence is skipped, as
/// `EmulatedCrazyflie::step` skips what lies before its `dt`.
const MAX_CATCH_UP: Duration = Duration::from_secs(1);

/// One emulated Crazyflie clamped to a test stand. Its firmware (`cfsim`: supervisor, commander
/// watchdog, log blocks, 1 ms ticks) runs on the host's clock, caught up to the host's time
/// whenever a frame reaches it, before the frame (the host sees a Crazyflie only through its
/// acks, so this is what it would see of one running on its own); the frame is handed over at
/// that time, not at the emulated dongle's air time. After each tick the airframe is put back at
/// its stand, level and at rest: the motors spin up when commanded, the battery sags under
/// thrust, nothing moves. That it runs at all is what a real Crazyflie does: it sends battery and
/// supervisor telemetry and applies its watchdogs (`bitcraze/crazyflie-firmware:
/// src/modules/src/supervisor.c`, `commander.c`), which the daemon's preflight needs.
struct StandCf {
    nrf: Nrf51<EmulatedCrazyflie>,
    host: SystemClock,
    stand_m: Vector3<f64>,
    /// Firmware time stepped to.
    stepped: Instant,
}

impl StandCf {
    fn catch_up(&mut self, now: Instant) {
        let tick = Duration::from_millis(1);
        let mut t = self.stepped.max(now.saturating_sub(MAX_CATCH_UP));
        while t + tick <= now {
            t = t + tick;
            let cf = self.nrf.device_mut();
            cf.step(t, tick.as_secs_f64(), Vector3::zeros());
            cf.airframe_mut().hold_at(self.stand_m);
        }
        self.stepped = t;
    }
}

impl AirPeer for StandCf {
    fn receive(&mut self, _air_time: Instant, frame: &AirFrame<'_>) -> Option<AirReply> {
        let now = self.host.now();
        self.catch_up(now);
        self.nrf.receive(now, frame)
    }
}

/// Every robot standing at its initial position, `rate_hz` frames per second.
pub struct StandingMocap {
    clock: SystemClock,
    period: Duration,
    next: Instant,
    frame: vicon::MocapFrame,
    pos: Vec<(vicon::BodyName, [f64; 3])>,
}

impl std::fmt::Debug for StandingMocap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StandingMocap")
            .field("bodies", &self.pos.len())
            .finish()
    }
}

impl StandingMocap {
    /// For the robots of `c`, stamped with `clock`.
    pub fn new(c: &Config, clock: SystemClock, rate_hz: u32) -> Self {
        let pos = c
            .robots
            .iter()
            .filter_map(|r| {
                let p = r.initial_position_m;
                vicon::BodyName::from_str(&r.mocap_name)
                    .ok()
                    .map(|n| (n, [p.x, p.y, p.z]))
            })
            .collect();
        let next = clock.now();
        StandingMocap {
            clock,
            period: Duration::from_micros(1_000_000 / u64::from(rate_hz.max(1))),
            next,
            frame: vicon::MocapFrame::default(),
            pos,
        }
    }
}

impl vicon::MocapSource for StandingMocap {
    fn recv_timeout(
        &mut self,
        timeout: Duration,
    ) -> Result<Option<&vicon::MocapFrame>, vicon::Error> {
        let now = self.clock.now();
        if self.next > now + timeout {
            self.clock.sleep_until(now + timeout);
            return Ok(None);
        }
        self.clock.sleep_until(self.next);
        self.next = self.next + self.period;
        let no = self.frame.frame_no.wrapping_add(1);
        self.frame.frame_no = no;
        self.frame.rx_time = self.clock.now();
        self.frame.bodies.clear();
        let d = 1e-4 * f64::from(no % 7);
        for (name, p) in &self.pos {
            let _ = self.frame.bodies.push(vicon::Body {
                name: *name,
                pos_m: [p[0] + d, p[1], p[2] + d],
                quat: vicon::Quat::IDENTITY,
                occluded: false,
            });
        }
        Ok(Some(&self.frame))
    }

    fn stats(&self) -> vicon::RxStats {
        vicon::RxStats {
            frames: u64::from(self.frame.frame_no),
            ..vicon::RxStats::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_crazyflie_on_the_stand_runs_its_firmware_and_does_not_move() {
        let stand_m = Vector3::new(0.5, -0.5, 0.0);
        let cf = EmulatedCrazyflie::new(
            CfConfig {
                start_pos_m: stand_m,
                ..CfConfig::default()
            },
            Instant::ZERO,
        );
        let mut s = StandCf {
            nrf: Nrf51::new(cf, 80, RateCode::R2M, [0xE7; 5]),
            host: SystemClock::new(),
            stand_m,
            stepped: Instant::ZERO,
        };
        let before = s.nrf.device().firmware().state_bitfield(Instant::ZERO);
        // Lifted off its stand: unheld it would fall; held, it is back after the first tick.
        s.nrf
            .device_mut()
            .airframe_mut()
            .set_position(Vector3::new(0.5, -0.5, 0.3));
        s.catch_up(Instant::from_millis(1500));
        assert_eq!(s.stepped, Instant::from_millis(1500));
        let bits = s.nrf.device().firmware().state_bitfield(s.stepped);
        // Its supervisor ran: from nothing to past its pre-flight checks, able to fly.
        assert_eq!(before & (1 << 3), 0, "{before:#x}");
        assert_ne!(bits & (1 << 3), 0, "{bits:#x}");
        assert_eq!(s.nrf.device().truth().pos_m, stand_m);
        // A long silence is skipped, not stepped tick by tick.
        s.catch_up(Instant::from_millis(100_000));
        assert_eq!(s.stepped, Instant::from_millis(100_000));
    }
}
