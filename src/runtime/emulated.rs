//! Emulated seams for running the real daemon threads without hardware (`flockd run
//! --emulated`, the tmux key test, the latency bench): one emulated Crazyradio 2.0 per dongle
//! the config names, an emulated Crazyflie (`cfsim`: nRF51 link layer and CRTP services, so the
//! connect handshake and TOCs work) per robot on it, and [`StandingMocap`], a mocap source that
//! reports every robot standing at its initial position (with a sub-millimetre dither so the
//! frozen-body check stays quiet) at a fixed rate, paced by the host clock. The emulated
//! Crazyflies' physics and firmware clock are not stepped, so they do not fly: this exercises
//! threads, keys, failsafes and timing, not flight (that is `flockd sim`).

use cfsim::nrf::Nrf51;
use cfsim::{CfConfig, EmulatedCrazyflie};
use flocktime::{Clock, Duration, Instant, SimClock, SystemClock};
use radio::dongle::{
    Crazyradio, DongleModel, DriverConfig, EmulatedCrazyradio, LinkModel, RateCode,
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
                Box::new(Nrf51::new(cf, u.channel.get(), rate, address)),
                LinkModel::PERFECT,
            );
        }
    }
    out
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
