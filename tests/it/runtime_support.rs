//! Shared helpers of the runtime/operator integration tests: a 3-UAV config, emulated Crazyradio
//! 2.0 dongles with recording safelink Crazyflies, a synthetic mocap feed, and a lock-step daemon.
#![allow(dead_code)]

use std::sync::{Arc, Mutex};

use cfsim::nrf::{Nrf51, RecordingDevice};
use flockd::config::Config;
use flockd::runtime::lockstep::LockStep;
use flockd::runtime::lockstep::Participant;
use flockd::runtime::wires::MocapPorts;
use flockd::runtime::{Daemon, DaemonOptions};
use flockd_core::station::uplink::is_estop;
use flocktime::{Clock, Duration, Instant, SimClock};
use radio::crtp::intent::ProtocolVersion;
use radio::dongle::{
    AirFrame, AirPeer, AirReply, Crazyradio, DongleModel, DriverConfig, EmulatedCrazyradio,
    LinkModel, RateCode,
};
use radio::uri::DongleSelector;

/// A config with `n` robots; robot i is on dongle `dongle_of(i)`, channel 80, address E7E7E7E7E{i+1}.
pub fn config(n: usize, dongle_of: impl Fn(usize) -> usize) -> Config {
    let mut y = String::from("robots:\n");
    for i in 0..n {
        let x = -0.5 + i as f64 * 0.5;
        y += &format!(
            "  cf{}:\n    uri: radio://{}/80/2M/E7E7E7E7{:02X}\n    initial_position_m: [{x}, 0.0, 0.0]\n    offset_m: [{x}, 0.0, 0.0]\n",
            i + 1,
            dongle_of(i),
            0xE1 + i
        );
    }
    y += "radio:\n  dongles:\n";
    let max_d = (0..n).map(&dongle_of).max().unwrap_or(0);
    for d in 0..=max_d {
        y += &format!("    - {{ dongle: {d}, kind: crazyradio2, inline_mode: true }}\n");
    }
    y += "mocap:\n  kind: vicon-udp\n  bind: 127.0.0.1:0\n  allowed_sender: 127.0.0.1\ngraph:\n  adjacency:\n";
    for i in 0..n {
        let row: Vec<&str> = (0..n).map(|j| if i == j { "0" } else { "1" }).collect();
        y += &format!("    - [{}]\n", row.join(", "));
    }
    y += &format!(
        "  pinning: [{}]\n  leader_m: [0.0, 0.0, 0.7]\nmission:\n  script:\n    - {{ at_s: 1000, do: takeoff }}\n",
        vec!["1"; n].join(", ")
    );
    let mut c = Config::from_yaml_str(&y, ".").expect("test config");
    c.mission.script.clear();
    c
}

/// An emulated Crazyflie radio that records when it heard an emergency stop.
pub struct RecCf {
    /// The link layer, in front of a bounded recording device.
    pub cf: Nrf51<RecordingDevice>,
    /// First emergency stop heard (unicast or broadcast), simulated time.
    pub estop_at: Option<Instant>,
    /// Setpoints (port 3) delivered.
    pub setpoints: u64,
    /// Answer the CRTP protocol version request (a Crazyflie that does not cannot be flown).
    pub answer_version: bool,
    /// Report battery and supervisor telemetry once, after the first packet it hears (a
    /// Crazyflie that does not cannot be flown either).
    pub report_telemetry: bool,
    telemetry_sent: bool,
}

/// The daemon's telemetry log block as a Crazyflie sends it: port 5 channel 2, block id,
/// 3-byte timestamp, `pm.vbat` f32, `supervisor.info` u16.
pub fn telemetry_packet(vbat_v: f32, supervisor: u16) -> Vec<u8> {
    let mut pkt = vec![0x52, flockd::runtime::radio::TELEMETRY_BLOCK_ID, 1, 0, 0];
    pkt.extend_from_slice(&vbat_v.to_le_bytes());
    pkt.extend_from_slice(&supervisor.to_le_bytes());
    pkt
}

/// `supervisor.info` of a Crazyflie ready to fly: can be armed, armed, auto-armed, can fly.
pub const SUPERVISOR_READY: u16 = 0x000F;

impl AirPeer for RecCf {
    fn receive(&mut self, now: Instant, f: &AirFrame<'_>) -> Option<AirReply> {
        let before = self.cf.device().counts().delivered;
        let r = self.cf.receive(now, f);
        if self.cf.silent {
            return r;
        }
        let any_estop =
            |p: &[u8]| is_estop(p, ProtocolVersion::LATEST) || is_estop(p, ProtocolVersion(11));
        let fresh = self.cf.device().counts().delivered > before;
        let last = self.cf.device().delivered().back().map(|p| p.bytes());
        let heard_estop = if f.address == radio::dongle::BROADCAST_ADDRESS {
            any_estop(f.payload)
        } else {
            fresh && last.is_some_and(any_estop)
        };
        if heard_estop && self.estop_at.is_none() {
            self.estop_at = Some(now);
        }
        if fresh && last.is_some_and(|p| p.first().is_some_and(|h| h >> 4 == 3)) {
            self.setpoints += 1;
        }
        // A minimal firmware: answer the CRTP protocol version request (platform port 13 ch 1,
        // query 0) with protocol 12, as 2026.04+ firmware does (`platformservice.c`).
        let version_request = self.answer_version
            && fresh
            && last.is_some_and(|p| p.len() == 2 && p[0] & 0xF3 == 0xD1 && p[1] == 0);
        if version_request {
            let _ = self.cf.device_mut().push_downlink(&[0xDD, 0, 12, 0, 0, 0]);
        }
        // Its telemetry block, as if the daemon had created it (this device has no log TOC).
        if self.report_telemetry && fresh && !self.telemetry_sent {
            self.telemetry_sent = true;
            let pkt = telemetry_packet(4.0, SUPERVISOR_READY);
            let _ = self.cf.device_mut().push_downlink(&pkt);
        }
        r
    }
}

/// A shared recording Crazyflie.
pub type Cf = Arc<Mutex<RecCf>>;

/// An emulated CR2 with one recording CF per address byte in `ids`.
pub fn dongle(
    clock: &SimClock,
    seed: u64,
    ids: &[u8],
) -> (Crazyradio<EmulatedCrazyradio>, Vec<Cf>) {
    let mut emu = EmulatedCrazyradio::new(DongleModel::CR2_LATEST, clock.clone(), seed);
    let mut cfs = Vec::new();
    for &id in ids {
        let cf = Arc::new(Mutex::new(RecCf {
            cf: Nrf51::recording(80, RateCode::R2M, [0xE7, 0xE7, 0xE7, 0xE7, id]),
            estop_at: None,
            setpoints: 0,
            answer_version: true,
            report_telemetry: true,
            telemetry_sent: false,
        }));
        emu.add_peer(Box::new(cf.clone()), LinkModel::PERFECT);
        cfs.push(cf);
    }
    (
        Crazyradio::open(emu, DriverConfig::default()).expect("open emulated dongle"),
        cfs,
    )
}

/// The robots' standing positions with a tiny deterministic dither (so the frozen-body check
/// does not fire), as mocap frames.
pub struct FakeMocap {
    names: Vec<String>,
    pos: Vec<[f64; 3]>,
    frame_no: u32,
    /// While false no frames are published (Vicon stream stopped).
    pub running: bool,
    /// Dither the poses (off: bit-identical repeats, as a resting body or a test sender gives).
    pub dither: bool,
    /// Where frames go.
    pub ports: Option<MocapPorts>,
}

impl FakeMocap {
    /// For the robots of `c`.
    pub fn new(c: &Config) -> Self {
        FakeMocap {
            names: c.robots.iter().map(|r| r.mocap_name.clone()).collect(),
            pos: c
                .robots
                .iter()
                .map(|r| {
                    [
                        r.initial_position_m.x,
                        r.initial_position_m.y,
                        r.initial_position_m.z,
                    ]
                })
                .collect(),
            frame_no: 0,
            running: true,
            dither: true,
            ports: None,
        }
    }

    /// The frame at `now`.
    pub fn frame(&mut self, now: Instant) -> vicon::MocapFrame {
        self.frame_no += 1;
        let mut f = vicon::MocapFrame {
            frame_no: self.frame_no,
            rx_time: now,
            ..Default::default()
        };
        let d = if self.dither {
            1e-4 * f64::from(self.frame_no % 7)
        } else {
            0.0
        };
        for (n, p) in self.names.iter().zip(self.pos.iter()) {
            let _ = f.bodies.push(vicon::Body {
                name: vicon::BodyName::from_str(n).unwrap(),
                pos_m: [p[0] + d, p[1], p[2] + d],
                quat: vicon::Quat::IDENTITY,
                occluded: false,
            });
        }
        f
    }
}

/// Every 5 ms (before the control tick of the same instant) a frame into the daemon's slot, if
/// running.
impl Participant for FakeMocap {
    fn step(&mut self, now: Instant) -> Instant {
        if self.running {
            let f = self.frame(now);
            if let Some(p) = &self.ports {
                p.slot.publish(&f);
                p.counters
                    .mocap_frames
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        }
        now + Duration::from_millis(5)
    }
}

/// A lock-step daemon over `dongles` emulated dongles for `c`.
pub struct Rig {
    pub ls: LockStep<EmulatedCrazyradio>,
    pub cfs: Vec<Cf>,
    pub mocap: FakeMocap,
}

impl Rig {
    pub fn new(c: &Config, n_dongles: usize, dongle_of: impl Fn(usize) -> usize) -> Self {
        let clock = SimClock::new();
        clock.set(Instant::from_millis(1));
        let mut dongles = Vec::new();
        let mut lane_clocks = Vec::new();
        let mut cfs = vec![None; c.robots.len()];
        for d in 0..n_dongles {
            let idx: Vec<usize> = (0..c.robots.len()).filter(|&i| dongle_of(i) == d).collect();
            let ids: Vec<u8> = idx.iter().map(|&i| 0xE1 + i as u8).collect();
            // Each dongle's transfers take time on its own clock (parallel dongles).
            let lane_clock = SimClock::new();
            lane_clock.set(clock.now());
            let (radio, rec) = dongle(&lane_clock, 7 + d as u64, &ids);
            for (k, i) in idx.iter().enumerate() {
                cfs[*i] = Some(rec[k].clone());
            }
            dongles.push((
                DongleSelector::Index(d as u8),
                radio,
                Arc::new(lane_clock.clone()) as Arc<dyn Clock>,
            ));
            lane_clocks.push(lane_clock);
        }
        let daemon = Daemon::build_with_lane_clocks(
            c,
            Arc::new(clock.clone()),
            dongles,
            None,
            &DaemonOptions::default(),
        )
        .expect("daemon builds");
        let ls = LockStep::new(daemon, clock, lane_clocks).expect("lock-step");
        let mut mocap = FakeMocap::new(c);
        mocap.ports = Some(ls.mocap_ports());
        Rig {
            ls,
            cfs: cfs.into_iter().map(|c| c.unwrap()).collect(),
            mocap,
        }
    }

    pub fn now(&self) -> Instant {
        self.ls.now()
    }

    /// Run to `t`.
    pub fn run_to(&mut self, t: Instant) {
        self.ls.run_until(t, &mut self.mocap);
    }

    /// Run in 5 ms steps until `pred` holds or `t` is reached; returns the time it held.
    pub fn run_until(
        &mut self,
        t: Instant,
        mut pred: impl FnMut(&Self) -> bool,
    ) -> Option<Instant> {
        while self.now() < t {
            if pred(self) {
                return Some(self.now());
            }
            let next = self.now() + Duration::from_millis(5);
            self.run_to(next);
        }
        pred(self).then(|| self.now())
    }

    /// Take off and switch to consensus; returns when in Consensus.
    pub fn fly_consensus(&mut self) {
        use flockd::mission::{MissionState, OperatorCommand, Task};
        self.run_to(Instant::from_millis(500));
        self.ls.operator().command(OperatorCommand::TakeOff);
        let hover = self.run_until(Instant::from_secs_f64(8.0), |r| {
            r.ls.control.state() == MissionState::Hover
        });
        assert!(
            hover.is_some(),
            "never reached Hover: {:?} refusal {:?}",
            self.ls.control.state(),
            self.ls.control.last_refusal()
        );
        self.ls
            .operator()
            .command(OperatorCommand::SwitchTask(Task::Consensus));
        let c = self.run_until(Instant::from_secs_f64(9.0), |r| {
            r.ls.control.state() == MissionState::Consensus
        });
        assert!(c.is_some());
    }
}

/// Seconds as an instant.
pub fn at(s: f64) -> Instant {
    Instant::from_secs_f64(s)
}

/// Simulated clock helper used by some tests.
pub fn now_of(c: &SimClock) -> Instant {
    c.now()
}
