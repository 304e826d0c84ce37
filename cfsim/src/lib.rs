//! The emulated Crazyflie (crate `flockd-cfsim`): one Crazyflie as the ground station sees it
//! over CRTP: the airframe plant and the flight firmware ([`plant`], [`firmware`]) behind the
//! STM32's CRTP services — setpoint and
//! HL decoding, localization, supervisor, platform, link, console, the param and log TOCs with
//! their CRCs, log blocks — plus a bounded downlink queue. Pure and driven by `now`: no clock
//! reads, no threads. The nRF51 radio link layer in front of it is [`nrf`]; the only sockets
//! are in [`udp_server`] (cflib's SITL format).
//!
//! The firmware is that of one real release, chosen by [`CfConfig::profile`]
//! ([`FirmwareProfile`]: 2023.02, 2023.06, 2025.12, 2026.04 and the 2026.04 brushless build),
//! and every release-dependent behaviour cites the crazyflie-firmware source it follows.
//!
//! Submodules: [`profile`] (release facts), [`firmware`] (commander, watchdog, e-stops, the
//! stabilizer loop), [`supervisor`] (state machine), [`planner`] (HL commander), `controller`
//! (setpoints and the control law), [`toc`] (tables and CRC), [`params`] (param store),
//! [`logging`] (log blocks), `services` (per-port request handling), [`nrf`] (the nRF51
//! safelink `AirPeer` and a bounded `RecordingDevice`).

#![deny(missing_docs)]

mod controller;
pub mod estimator;
pub mod firmware;
pub mod logging;
pub mod nrf;
pub mod params;
pub mod planner;
pub mod plant;
pub mod profile;
mod services;
pub mod supervisor;
pub mod toc;
pub mod udp_server;

use crate::firmware::{Firmware, FirmwareInput, FirmwareParams, SupervisorState};
use crate::plant::{Airframe, AirframeParams, AirframeState};
pub use crate::profile::FirmwareProfile;
use flocktime::{Duration, Instant};
use logging::LogBlocks;
use nalgebra::Vector3;
use params::ParamStore;
use radio::crtp::{CrtpError, CrtpHeader, CrtpPacket, CrtpPort, Message, MAX_PAYLOAD};
use std::collections::VecDeque;
use toc::LogSource;

/// Firmware tick: the firmware and the plant both run at 1 kHz.
pub const TICK: Duration = Duration::from_millis(1);
/// An uplink packet within this time counts as "connected" (`radio.isConnected`).
pub const CONNECTED_TIMEOUT: Duration = Duration::from_millis(1000);
/// Pending delayed echo replies (`crtpsrv.echoDelay`) held at once; more are dropped.
const MAX_PENDING_ECHOES: usize = 4;

/// How one emulated Crazyflie is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CfConfig {
    /// Radio address (5 bytes in the low 40 bits); the low byte is the CF's id in packed
    /// localization broadcasts.
    pub address: u64,
    /// Airframe constants.
    pub airframe: AirframeParams,
    /// Firmware tunables (hover PWM, HL group mask).
    pub firmware: FirmwareParams,
    /// Where it sits at boot, m.
    pub start_pos_m: Vector3<f64>,
    /// Downlink queue capacity in packets; packets beyond it are dropped and counted.
    pub downlink_capacity: usize,
    /// The firmware release it runs (protocol version, watchdog and lock behaviour, which
    /// e-stop it obeys, arming); the default is the newest brushed release.
    pub profile: FirmwareProfile,
}

impl Default for CfConfig {
    fn default() -> Self {
        CfConfig {
            address: 0xE7_E7E7_E7E7,
            airframe: AirframeParams::default(),
            firmware: FirmwareParams::default(),
            start_pos_m: Vector3::zeros(),
            downlink_capacity: 64,
            profile: FirmwareProfile::default(),
        }
    }
}

impl CfConfig {
    /// The CRTP protocol version its firmware answers on port 13.
    pub fn protocol_version(&self) -> u8 {
        self.profile.protocol_version()
    }

    /// The CF's id: the low byte of its radio address.
    pub fn id(&self) -> u8 {
        (self.address & 0xFF) as u8
    }

    /// The radio address as 5 bytes, most significant first.
    pub fn address_bytes(&self) -> [u8; 5] {
        let b = self.address.to_be_bytes();
        [b[3], b[4], b[5], b[6], b[7]]
    }
}

/// Why an uplink packet did nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CfRxError {
    /// The bytes do not decode as a CRTP message.
    #[error("malformed CRTP packet: {0}")]
    Malformed(CrtpError),
    /// A well-formed message the emulation does not implement (e.g. trajectories, hover).
    #[error("unsupported CRTP message on port {port} channel {channel}")]
    Unsupported {
        /// Port.
        port: u8,
        /// Channel.
        channel: u8,
    },
}

/// Traffic counters of one emulated Crazyflie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CfCounters {
    /// Uplink packets handed to the services (null packets excluded).
    pub rx_packets: u64,
    /// Uplink packets per port.
    pub rx_by_port: [u64; 16],
    /// Null packets dropped.
    pub rx_null: u64,
    /// Malformed uplink packets.
    pub rx_malformed: u64,
    /// Well-formed but unsupported uplink packets.
    pub rx_unsupported: u64,
    /// Packets queued for the downlink.
    pub tx_packets: u64,
    /// Downlink packets dropped because the queue was full.
    pub tx_dropped: u64,
    /// Packed-localization items for other CFs (peer positions).
    pub peer_positions: u64,
}

/// A console line assembler: chunks of ≤ 30 bytes, sent on '\n' or when full.
#[derive(Debug, Clone, Copy)]
struct Console {
    buf: [u8; MAX_PAYLOAD],
    len: usize,
}

/// One emulated Crazyflie: airframe + firmware + CRTP services + downlink queue.
#[derive(Debug, Clone)]
pub struct EmulatedCrazyflie {
    cfg: CfConfig,
    airframe: Airframe,
    firmware: Firmware,
    params: ParamStore,
    logs: LogBlocks,
    boot: Instant,
    last_tick: Instant,
    downlink: VecDeque<CrtpPacket>,
    counters: CfCounters,
    console: Console,
    echoes: [Option<(Instant, CrtpPacket)>; MAX_PENDING_ECHOES],
    last_state: SupervisorState,
    log_crc: u32,
    param_crc: u32,
    window_start: Instant,
    rx_in_window: u32,
    tx_in_window: u32,
    rx_rate: u16,
    tx_rate: u16,
    last_rx: Option<Instant>,
    rssi_db: u8,
}

/// The header of a downlink packet: the firmware leaves the link bits 0 (the nRF51 stamps them).
fn down_header(port: CrtpPort, channel: u8) -> CrtpHeader {
    CrtpHeader::new(port, channel).with_link_bits(0)
}

impl EmulatedCrazyflie {
    /// Boot a Crazyflie at `now` (a new one is a reboot: every latch is cleared).
    pub fn new(cfg: CfConfig, now: Instant) -> Self {
        let mut cf = EmulatedCrazyflie {
            airframe: Airframe::new(cfg.airframe, cfg.start_pos_m),
            firmware: Firmware::with_profile(cfg.firmware, cfg.profile),
            params: ParamStore::new(cfg.firmware.group_mask),
            logs: LogBlocks::new(toc::log_toc(cfg.profile)),
            boot: now,
            last_tick: now,
            downlink: VecDeque::with_capacity(cfg.downlink_capacity),
            counters: CfCounters::default(),
            console: Console {
                buf: [0; MAX_PAYLOAD],
                len: 0,
            },
            echoes: [None; MAX_PENDING_ECHOES],
            last_state: SupervisorState::NotInitialized,
            log_crc: toc::log_toc_crc(toc::log_toc(cfg.profile)),
            param_crc: toc::param_toc_crc(),
            window_start: now,
            rx_in_window: 0,
            tx_in_window: 0,
            rx_rate: 0,
            tx_rate: 0,
            last_rx: None,
            rssi_db: 40,
            cfg,
        };
        cf.print(b"SYS: flockd emulated Crazyflie booted\n");
        cf.print(b"SYS: firmware ");
        cf.print(cfg.profile.release_tag().as_bytes());
        if cfg.profile.requires_arming() {
            cf.print(b", arming required, thrust locked until a zero-thrust setpoint\n");
        } else {
            cf.print(b", auto-armed, thrust locked until a zero-thrust setpoint\n");
        }
        cf
    }

    /// The firmware release it runs.
    pub fn profile(&self) -> FirmwareProfile {
        self.cfg.profile
    }

    /// Its configuration.
    pub fn config(&self) -> &CfConfig {
        &self.cfg
    }

    /// Its id (radio address & 0xFF).
    pub fn id(&self) -> u8 {
        self.cfg.id()
    }

    /// The true physical state (the onboard estimate equals it, see `firmware.rs`).
    pub fn truth(&self) -> &AirframeState {
        self.airframe.state()
    }

    /// The airframe (for scripted disturbances such as `set_position`).
    pub fn airframe_mut(&mut self) -> &mut Airframe {
        &mut self.airframe
    }

    /// The firmware (supervisor state, locks, last motor command).
    pub fn firmware(&self) -> &Firmware {
        &self.firmware
    }

    /// Battery voltage, V.
    pub fn battery_v(&self) -> f64 {
        self.airframe.state().battery_v
    }

    /// Traffic counters.
    pub fn counters(&self) -> &CfCounters {
        &self.counters
    }

    /// Current value of parameter `"group.name"`, if it exists.
    pub fn param(&self, full_name: &str) -> Option<f64> {
        toc::find_param_full(full_name).and_then(|id| self.params.get(id))
    }

    /// The log TOC CRC and the param TOC CRC.
    pub fn toc_crcs(&self) -> (u32, u32) {
        (self.log_crc, self.param_crc)
    }

    /// Log blocks in use and running.
    pub fn log_blocks(&self) -> (usize, usize) {
        (self.logs.len(), self.logs.running())
    }

    /// Time of boot.
    pub fn boot_time(&self) -> Instant {
        self.boot
    }

    /// Set the RSSI magnitude the radio reports in `radio.rssi` (e.g. 45 for −45 dBm).
    pub fn set_rssi_db(&mut self, rssi_db: u8) {
        self.rssi_db = rssi_db;
    }

    /// Downlink packets waiting.
    pub fn downlink_len(&self) -> usize {
        self.downlink.len()
    }

    /// Take the next downlink packet (header link bits 0).
    pub fn pop_downlink(&mut self) -> Option<CrtpPacket> {
        self.downlink.pop_front()
    }

    fn ms_since_boot(&self, t: Instant) -> u64 {
        t.saturating_duration_since(self.boot).as_millis() as u64
    }

    fn push_downlink(&mut self, p: CrtpPacket) {
        if self.downlink.len() >= self.cfg.downlink_capacity {
            self.counters.tx_dropped += 1;
            return;
        }
        self.downlink.push_back(p);
        self.counters.tx_packets += 1;
        self.tx_in_window = self.tx_in_window.saturating_add(1);
    }

    /// Queue a message reply on its own endpoint.
    fn send<M: Message>(&mut self, m: &M) {
        if let Ok(p) = CrtpPacket::from_payload(down_header(M::PORT, M::CHANNEL), m) {
            self.push_downlink(p);
        }
    }

    /// Queue raw bytes on an endpoint.
    fn send_raw(&mut self, port: CrtpPort, channel: u8, data: &[u8]) {
        if let Ok(p) = CrtpPacket::new(down_header(port, channel), data) {
            self.push_downlink(p);
        }
    }

    /// Print console text (chunks go out on '\n' or every 30 bytes).
    fn print(&mut self, text: &[u8]) {
        for &b in text {
            if let Some(slot) = self.console.buf.get_mut(self.console.len) {
                *slot = b;
                self.console.len += 1;
            }
            if b == b'\n' || self.console.len >= MAX_PAYLOAD {
                let c = self.console;
                self.send_raw(CrtpPort::Console, 0, c.buf.get(..c.len).unwrap_or_default());
                self.console.len = 0;
            }
        }
    }

    fn apply(&mut self, now: Instant, input: &FirmwareInput) -> Option<u8> {
        let r = self.firmware.handle(now, input, self.airframe.state());
        self.note_state();
        r
    }

    /// 2023.02's `stabilizer.stop` *is* the stabilizer's e-stop flag (@2023.02:stabilizer.c
    /// ~l.374), which the localization e-stop and its watchdog also set and clear.
    fn sync_stop_param(&mut self) {
        if self.cfg.profile.has_supervisor_state_machine() {
            return;
        }
        if let Some(id) = toc::find_param_full("stabilizer.stop") {
            let v = f64::from(u8::from(self.firmware.stabilizer_stop()));
            if self.params.get(id) != Some(v) {
                self.params.set_internal(id, v);
            }
        }
    }

    /// Print supervisor transitions to the console.
    fn note_state(&mut self) {
        self.sync_stop_param();
        let s = self.firmware.supervisor_state();
        if s == self.last_state {
            return;
        }
        self.last_state = s;
        match s {
            SupervisorState::WarningLevelOut => {
                self.print(b"SUP: no setpoint for 500 ms, levelling out\n");
            }
            SupervisorState::Locked => {
                // The firmware's own line is "SUP: Locked, reboot required"
                // (@2026.04:supervisor.c ~l.296-298); the reason is the emulation's.
                let reason = self.firmware.lock_reason().unwrap_or("locked");
                self.print(b"SUP: Locked, reboot required\n");
                self.print(b"SYS: ");
                self.print(reason.as_bytes());
                self.print(b": locked until reboot\n");
            }
            _ => {}
        }
    }

    /// Handle one uplink CRTP frame (header + 0-30 data bytes) arriving at `now`. Null packets
    /// are dropped; errors are also counted.
    pub fn receive_crtp(&mut self, now: Instant, frame: &[u8]) -> Result<(), CfRxError> {
        let pkt = match CrtpPacket::parse(frame) {
            Ok(p) => p,
            Err(e) => {
                self.counters.rx_malformed += 1;
                return Err(CfRxError::Malformed(e));
            }
        };
        let h = pkt.header();
        if h.is_null() {
            self.counters.rx_null += 1;
            return Ok(());
        }
        self.counters.rx_packets += 1;
        let port = u8::from(h.port) & 0x0F;
        if let Some(c) = self.counters.rx_by_port.get_mut(usize::from(port)) {
            *c += 1;
        }
        self.rx_in_window = self.rx_in_window.saturating_add(1);
        self.last_rx = Some(now);
        let r = self.dispatch(now, &pkt);
        match r {
            Err(CfRxError::Malformed(_)) => self.counters.rx_malformed += 1,
            Err(CfRxError::Unsupported { .. }) => self.counters.rx_unsupported += 1,
            Ok(()) => {}
        }
        r
    }

    /// Advance firmware and airframe by `dt_s` of simulated time ending at `now`, in 1 ms
    /// ticks on whole milliseconds (a fraction left over carries to the next call), with the
    /// world-frame external force `external_force_n` held. Queues due log packets, delayed
    /// echoes and console messages.
    pub fn step(&mut self, now: Instant, dt_s: f64, external_force_n: Vector3<f64>) {
        let dt = Duration::from_secs_f64(if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 });
        let start = now.saturating_sub(dt);
        if self.last_tick < start {
            self.last_tick = start;
        }
        let tick_us = TICK.as_micros() as u64;
        let mut t = Instant::from_micros((self.last_tick.as_micros() / tick_us + 1) * tick_us);
        while t <= now {
            let cmd = self.firmware.step(t, self.airframe.state());
            self.airframe
                .advance(TICK.as_secs_f64(), &cmd, external_force_n);
            self.services_tick(t);
            self.last_tick = t;
            t = t + TICK;
        }
    }

    fn services_tick(&mut self, t: Instant) {
        self.note_state();
        if t.saturating_duration_since(self.window_start) >= Duration::from_secs(1) {
            self.rx_rate = self.rx_in_window.min(u32::from(u16::MAX)) as u16;
            self.tx_rate = self.tx_in_window.min(u32::from(u16::MAX)) as u16;
            self.rx_in_window = 0;
            self.tx_in_window = 0;
            self.window_start = t;
        }
        for i in 0..MAX_PENDING_ECHOES {
            if let Some(Some((due, p))) = self.echoes.get(i).copied() {
                if due <= t {
                    if let Some(slot) = self.echoes.get_mut(i) {
                        *slot = None;
                    }
                    self.push_downlink(p);
                }
            }
        }
        let ms = self.ms_since_boot(t);
        if self.logs.next_due_ms().is_some_and(|d| d <= ms) {
            let snap = self.snapshot(t);
            let mut out: [Option<CrtpPacket>; toc::LOG_MAX_BLOCKS as usize] =
                [None; toc::LOG_MAX_BLOCKS as usize];
            let mut n = 0usize;
            self.logs.emit_due(
                ms,
                |s| snap.get(s),
                |d| {
                    if let Some(slot) = out.get_mut(n) {
                        *slot = CrtpPacket::from_payload(down_header(CrtpPort::Log, 2), &d).ok();
                        n += 1;
                    }
                },
            );
            for p in out.into_iter().flatten() {
                self.push_downlink(p);
            }
        }
    }

    fn snapshot(&self, t: Instant) -> Snapshot {
        let s = self.airframe.state();
        let p = &self.cfg.airframe;
        let low_v = self.param("pm.lowVoltage").unwrap_or(3.2);
        let level = ((s.battery_v - p.battery_empty_v) / (p.battery_full_v - p.battery_empty_v))
            .clamp(0.0, 1.0)
            * 100.0;
        let connected = self
            .last_rx
            .is_some_and(|r| t.saturating_duration_since(r) < CONNECTED_TIMEOUT);
        Snapshot {
            state: *s,
            thrust_pwm: self.firmware.last_output().thrust_pwm,
            battery_level: level,
            pm_state: if s.battery_v < low_v { 3.0 } else { 0.0 },
            rssi_db: self.rssi_db,
            connected,
            rx_rate: self.rx_rate,
            tx_rate: self.tx_rate,
            supervisor: self.firmware.state_bitfield(t),
        }
    }

    /// The current value of log variable `"group.name"` (what a log block would carry now).
    pub fn log_value(&self, full_name: &str) -> Option<f64> {
        let d = toc::LOG_TOC.get(usize::from(toc::find_log(full_name)?))?;
        Some(self.snapshot(self.last_tick).get(d.source))
    }
}

/// Everything log variables read, taken once per log emission.
#[derive(Debug, Clone, Copy)]
struct Snapshot {
    state: AirframeState,
    thrust_pwm: f64,
    battery_level: f64,
    pm_state: f64,
    rssi_db: u8,
    connected: bool,
    rx_rate: u16,
    tx_rate: u16,
    supervisor: u16,
}

impl Snapshot {
    fn get(&self, s: LogSource) -> f64 {
        let st = &self.state;
        match s {
            LogSource::CrtpRxRate => self.rx_rate.into(),
            LogSource::CrtpTxRate => self.tx_rate.into(),
            LogSource::Vbat => st.battery_v,
            LogSource::VbatMv => (st.battery_v * 1000.0).round(),
            LogSource::PmState => self.pm_state,
            LogSource::BatteryLevel => self.battery_level,
            LogSource::RadioRssi => self.rssi_db.into(),
            LogSource::RadioConnected => u8::from(self.connected).into(),
            LogSource::Thrust => self.thrust_pwm,
            LogSource::X => st.pos_m.x,
            LogSource::Y => st.pos_m.y,
            LogSource::Z => st.pos_m.z,
            LogSource::Vx => st.vel_mps.x,
            LogSource::Vy => st.vel_mps.y,
            LogSource::Vz => st.vel_mps.z,
            LogSource::Roll => st.roll_rad.to_degrees(),
            LogSource::Pitch => st.pitch_rad.to_degrees(),
            LogSource::Yaw => st.yaw_rad.to_degrees(),
            LogSource::SysCanFly => ((self.supervisor >> 3) & 1).into(),
            LogSource::SysIsFlying => ((self.supervisor >> 4) & 1).into(),
            LogSource::SysIsTumbled => ((self.supervisor >> 5) & 1).into(),
            LogSource::SupervisorInfo => self.supervisor.into(),
        }
    }
}

/// Something that takes uplink CRTP frames and yields downlink packets: an emulated
/// Crazyflie, or one shared behind a mutex with the physics loop. The radio link layer
/// ([`nrf::Nrf51`]) and the UDP server talk to this.
pub trait CrtpDevice {
    /// Deliver one uplink frame (header + data) at `now`. Errors are the device's to count.
    fn uplink(&mut self, now: Instant, frame: &[u8]);
    /// Deliver one frame heard on the broadcast address. The nRF51 tells the STM32 apart
    /// (`SYSLINK_RADIO_RAW_BROADCAST`, `crazyflie2-nrf-firmware:src/main.c`); by default it is
    /// handled like any uplink frame.
    fn uplink_broadcast(&mut self, now: Instant, frame: &[u8]) {
        self.uplink(now, frame);
    }
    /// Take the next downlink packet, if any.
    fn downlink(&mut self) -> Option<CrtpPacket>;
}

impl CrtpDevice for EmulatedCrazyflie {
    fn uplink(&mut self, now: Instant, frame: &[u8]) {
        // Counted inside; the caller has nothing to do with the error.
        let _ = self.receive_crtp(now, frame);
    }
    fn downlink(&mut self) -> Option<CrtpPacket> {
        self.pop_downlink()
    }
}

/// A device shared with the loop that steps it (a poisoned lock makes it deaf and mute).
impl<D: CrtpDevice> CrtpDevice for std::sync::Arc<std::sync::Mutex<D>> {
    fn uplink(&mut self, now: Instant, frame: &[u8]) {
        if let Ok(mut d) = self.lock() {
            d.uplink(now, frame);
        }
    }
    fn uplink_broadcast(&mut self, now: Instant, frame: &[u8]) {
        if let Ok(mut d) = self.lock() {
            d.uplink_broadcast(now, frame);
        }
    }
    fn downlink(&mut self) -> Option<CrtpPacket> {
        self.lock().ok()?.downlink()
    }
}
