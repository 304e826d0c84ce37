//! The radio side of the daemon: [`RadioBatch`] (what the control thread hands over per tick —
//! a latest-value slot per radio thread), the CRTP encoders for setpoints and the emergency stop,
//! and [`RadioCore`], one per dongle: it owns the `Crazyradio` and its `Scheduler`, acts on the
//! shared kill epoch directly (broadcast + unicast emergency stop ahead of anything else, so a
//! stuck control thread cannot delay a kill), submits batches, carries out one USB transfer per
//! [`RadioCore::service`] call, handles the downlink (console lines into the log, the telemetry
//! log block) and publishes each UAV's link status. [`run_radio_thread`] is the thread body.

use std::sync::Arc;

use flocktime::{Clock, Duration, Instant};
use radio::crtp::intent::{ProtocolVersion, SafetyIntent, SetpointIntent};
use radio::crtp::{commander::RpytSetpoint, dispatch::Downlink, CrtpPacket};
use radio::dongle::{Crazyradio, ErrorKind, RadioTarget, UsbBackend};
use radio::link::scheduler::{execute, PoseItem, Scheduler, SchedulerConfig, Transfer};
use radio::link::{Frame, LinkConfig, LinkState};

use super::services::LinkServices;
use super::shared::{Shared, UavLink};
use super::toc_cache::TocCache;
use crate::control::Command;

/// Log block id the daemon uses for its telemetry block (`pm.vbat` as float, then
/// `supervisor.info` as u16). A log-data packet with this id updates the battery and supervisor
/// status of the UAV.
pub const TELEMETRY_BLOCK_ID: u8 = 0x42;

/// How often a radio core publishes link status.
pub const LINK_PUBLISH_PERIOD: Duration = Duration::from_millis(2);

/// What the control thread hands one radio thread per tick (indices are link indices of that
/// radio thread).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RadioBatch {
    /// The kill epoch the control thread had seen when it built this batch; a radio thread drops
    /// batches older than the newest kill.
    pub kill_epoch: u64,
    /// New setpoint per link, if one is due this tick.
    pub setpoints: Vec<Option<Frame>>,
    /// Poses to stream (packed broadcast), if due this tick.
    pub poses: Vec<PoseItem>,
    /// True when `poses` is meant to be sent this tick.
    pub send_poses: bool,
    /// When the control tick that built it started.
    pub created: Instant,
}

impl RadioBatch {
    /// An empty batch for `links` links (capacity reserved).
    pub fn with_links(links: usize) -> Self {
        RadioBatch {
            kill_epoch: 0,
            setpoints: vec![None; links],
            poses: Vec::with_capacity(links),
            send_poses: false,
            created: Instant::ZERO,
        }
    }
}

/// Errors of the encoders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The CRTP codec refused.
    #[error("CRTP encoding failed: {0:?}")]
    Crtp(radio::crtp::CrtpError),
    /// The frame does not fit a radio frame.
    #[error("frame does not fit: {0}")]
    Frame(radio::link::LinkError),
}

fn frame_of(p: &CrtpPacket) -> Result<Frame, EncodeError> {
    let mut buf = [0u8; 32];
    let n = p.emit(&mut buf).map_err(EncodeError::Crtp)?;
    Frame::new(buf.get(..n).unwrap_or(&[])).map_err(|e| EncodeError::Frame(e.into()))
}

/// The legacy RPYT setpoint for a controller command (the encoder applies the wire negations).
pub fn setpoint_frame(c: &Command, proto: ProtocolVersion) -> Result<Frame, EncodeError> {
    let sp = RpytSetpoint {
        roll_deg: c.roll_deg as f32,
        pitch_deg: c.pitch_deg as f32,
        yaw_rate_dps: c.yaw_rate_dps as f32,
        thrust_pwm: c.thrust_pwm,
    };
    let p = SetpointIntent::Rpyt(sp)
        .encode(proto)
        .map_err(EncodeError::Crtp)?;
    frame_of(&p)
}

/// The emergency-stop frame for `proto`.
pub fn estop_frame(proto: ProtocolVersion) -> Result<Frame, EncodeError> {
    let p = SafetyIntent::EmergencyStop
        .encode(proto)
        .map_err(EncodeError::Crtp)?;
    frame_of(&p)
}

/// The emergency stop in the pre-2026 form (localization port 6 type 3), which every firmware
/// since 2020 still accepts. It goes out as the broadcast, the `proto` form as the unicast, so a
/// kill stops a Crazyflie whatever protocol version it actually runs.
pub fn estop_legacy_frame() -> Result<Frame, EncodeError> {
    estop_frame(ProtocolVersion(11))
}

/// True when `payload` (as an emulated Crazyflie receives it, link bits set) is the emergency
/// stop of `proto`.
pub fn is_estop(payload: &[u8], proto: ProtocolVersion) -> bool {
    let Ok(f) = estop_frame(proto) else {
        return false;
    };
    match (payload.split_first(), f.bytes().split_first()) {
        (Some((h, rest)), Some((eh, erest))) => (h & 0xF3) == (eh & 0xF3) && rest == erest,
        _ => false,
    }
}

/// One Crazyflie on a dongle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSpec {
    /// UAV index (config order).
    pub uav: usize,
    /// Where it listens.
    pub target: RadioTarget,
    /// Link settings.
    pub link: LinkConfig,
}

/// Counters of one radio core.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RadioCounters {
    /// USB transfers carried out.
    pub transfers: u64,
    /// Transfers that failed in the driver.
    pub errors: u64,
    /// Batches submitted.
    pub batches: u64,
    /// Batches dropped because they predate a kill.
    pub stale_batches: u64,
    /// Emergency stops started (kill epochs acted on).
    pub kills: u64,
    /// Console lines logged.
    pub console_lines: u64,
}

/// One dongle's radio loop state.
pub struct RadioCore<B: UsbBackend> {
    index: usize,
    radio: Crazyradio<B>,
    sched: Scheduler,
    uav_of_link: Vec<usize>,
    names: Vec<String>,
    batch_seen: u64,
    batch: RadioBatch,
    kill_seen: u64,
    estop: Frame,
    estop_legacy: Frame,
    dongle_ok: bool,
    local: Vec<UavLink>,
    console: Vec<String>,
    last_publish: Option<Instant>,
    counters: RadioCounters,
    services: Vec<LinkServices>,
    relink: Vec<bool>,
}

impl<B: UsbBackend> std::fmt::Debug for RadioCore<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RadioCore")
            .field("index", &self.index)
            .field("links", &self.uav_of_link)
            .field("counters", &self.counters)
            .finish()
    }
}

impl<B: UsbBackend> RadioCore<B> {
    /// Radio thread `index` over `radio`, serving `links` (`names` indexed by UAV).
    pub fn new(
        index: usize,
        radio: Crazyradio<B>,
        links: &[LinkSpec],
        sched_cfg: SchedulerConfig,
        proto: ProtocolVersion,
        names: &[String],
        now: Instant,
    ) -> Result<Self, RuntimeRadioError> {
        let mut sched = Scheduler::new(SchedulerConfig {
            max_links: sched_cfg.max_links.max(links.len()),
            ..sched_cfg
        });
        for l in links {
            sched
                .add_link(l.target, l.link, now)
                .map_err(RuntimeRadioError::Link)?;
        }
        Ok(RadioCore {
            index,
            radio,
            sched,
            uav_of_link: links.iter().map(|l| l.uav).collect(),
            names: names.to_vec(),
            batch_seen: 0,
            batch: RadioBatch::with_links(links.len()),
            kill_seen: 0,
            estop: estop_frame(proto).map_err(RuntimeRadioError::Encode)?,
            estop_legacy: estop_legacy_frame().map_err(RuntimeRadioError::Encode)?,
            dongle_ok: true,
            local: vec![UavLink::default(); links.len()],
            console: vec![String::new(); links.len()],
            last_publish: None,
            counters: RadioCounters::default(),
            services: Vec::new(),
            relink: vec![false; links.len()],
        })
    }

    /// Run the Crazyflie services at connect on every link (log reset, TOCs through `cache`,
    /// `params[uav]` written by name, the telemetry block; see [`super::services`]). Without
    /// this call no services run (battery and supervisor stay unknown).
    pub fn with_services(mut self, cache: Arc<TocCache>, params: &[Vec<(String, f64)>]) -> Self {
        self.services = self
            .uav_of_link
            .iter()
            .map(|&u| {
                let name = self.names.get(u).map_or("?", String::as_str);
                let p = params.get(u).cloned().unwrap_or_default();
                LinkServices::new(name, p, Arc::clone(&cache))
            })
            .collect();
        self
    }

    /// The services of link `link`, if running.
    pub fn services(&self, link: usize) -> Option<&LinkServices> {
        self.services.get(link)
    }

    fn pump_services(&mut self, now: Instant) {
        for (k, s) in self.services.iter_mut().enumerate() {
            if s.idle() {
                continue;
            }
            if let Some(p) = s.poll(now) {
                match frame_of(&p) {
                    Ok(f) => {
                        if let Err(e) = self.sched.submit_param(k, f.bytes()) {
                            tracing::debug!(radio = self.index, link = k, error = %e, "service request not queued (retried later)");
                        }
                    }
                    Err(e) => {
                        tracing::warn!(radio = self.index, error = %e, "service request does not encode")
                    }
                }
            }
        }
    }

    /// The UAV index of each link.
    pub fn uavs(&self) -> &[usize] {
        &self.uav_of_link
    }

    /// Counters.
    pub fn counters(&self) -> RadioCounters {
        self.counters
    }

    /// The driver (e.g. the emulated backend in tests).
    pub fn radio_mut(&mut self) -> &mut Crazyradio<B> {
        &mut self.radio
    }

    /// The scheduler.
    pub fn scheduler(&self) -> &Scheduler {
        &self.sched
    }

    /// The dongle still answers.
    pub fn dongle_ok(&self) -> bool {
        self.dongle_ok
    }

    fn check_kill(&mut self, shared: &Shared) {
        let epoch = shared.kill_epoch();
        if epoch != self.kill_seen {
            self.kill_seen = epoch;
            self.counters.kills += 1;
            let (f, b) = (self.estop, self.estop_legacy);
            if let Err(e) = self.sched.emergency_stop(f.bytes(), Some(b.bytes())) {
                tracing::error!(radio = self.index, error = %e, "emergency stop not queued");
            }
            tracing::warn!(
                radio = self.index,
                epoch,
                "emergency stop sent to every Crazyflie"
            );
        }
    }

    fn take_batch(&mut self, shared: &Shared) {
        let Some(slot) = shared.batches.get(self.index) else {
            return;
        };
        if !slot.read_if_newer(&mut self.batch_seen, &mut self.batch) {
            return;
        }
        if self.batch.kill_epoch < self.kill_seen {
            self.counters.stale_batches += 1;
            return;
        }
        self.counters.batches += 1;
        for (link, sp) in self.batch.setpoints.iter().enumerate() {
            if let Some(f) = sp {
                let _ = self.sched.submit_setpoint(link, f.bytes());
            }
        }
        if self.batch.send_poses && !self.batch.poses.is_empty() {
            self.sched.submit_poses(&self.batch.poses);
        }
    }

    /// One step: act on a new kill, take a new batch, carry out at most one USB transfer, handle
    /// its downlink, publish link status when due. Returns true if a transfer was made.
    pub fn service(&mut self, shared: &Shared, clock: &dyn Clock) -> bool {
        self.check_kill(shared);
        self.take_batch(shared);
        let now = clock.now();
        if !self.dongle_ok {
            self.publish(shared, now, true);
            return false;
        }
        self.pump_services(now);
        let Some(t) = self.sched.next(now) else {
            self.publish(shared, now, false);
            return false;
        };
        let (c, err) = execute(&mut self.radio, &mut self.sched, &t, || clock.now());
        self.counters.transfers += 1;
        if let Transfer::Unicast {
            link,
            class: radio::link::scheduler::Class::EmergencyStop,
            ..
        } = t
        {
            if let Some(l) = self.local.get_mut(link) {
                l.estops_acked = l.estops_acked.saturating_add(1);
            }
        }
        if let Some(e) = err {
            self.counters.errors += 1;
            if matches!(e.kind(), ErrorKind::Disconnected | ErrorKind::NotFound) {
                tracing::error!(radio = self.index, error = %e, "dongle lost: its links are lost");
                self.dongle_ok = false;
            }
        }
        if let Some((link, frame)) = c.downlink {
            self.on_downlink(link, &frame);
        }
        let now = clock.now();
        self.publish(shared, now, false);
        true
    }

    fn on_downlink(&mut self, link: usize, frame: &Frame) {
        let Ok(p) = CrtpPacket::parse(frame.bytes()) else {
            return;
        };
        let Ok(d) = Downlink::decode(&p) else {
            return;
        };
        if let Some(s) = self.services.get_mut(link) {
            s.on_downlink(&d);
        }
        match d {
            Downlink::Console(t) => {
                let Some(buf) = self.console.get_mut(link) else {
                    return;
                };
                buf.push_str(&String::from_utf8_lossy(t.text.as_bytes()));
                while let Some(pos) = buf.find('\n') {
                    let line: String = buf.drain(..=pos).collect();
                    let uav = self.uav_of_link.get(link).copied().unwrap_or(0);
                    let name = self.names.get(uav).map_or("?", String::as_str);
                    tracing::info!(cf = name, "console: {}", line.trim_end());
                    self.counters.console_lines += 1;
                }
                if buf.len() > 512 {
                    buf.clear();
                }
            }
            Downlink::LogData(ld) => {
                if let Some(l) = self.local.get_mut(link) {
                    apply_telemetry(&ld, l);
                }
            }
            _ => {}
        }
    }

    fn publish(&mut self, shared: &Shared, now: Instant, force: bool) {
        if !force
            && self
                .last_publish
                .is_some_and(|t| now - t < LINK_PUBLISH_PERIOD)
        {
            return;
        }
        self.last_publish = Some(now);
        for (k, l) in self.local.iter_mut().enumerate() {
            let Some(link) = self.sched.link(k) else {
                continue;
            };
            let h = link.health(now);
            let acked_once = link.stats().last_ack().is_some();
            let up = matches!(link.state(), LinkState::Up { .. });
            l.connected = l.connected || (up && acked_once);
            l.link_ok = self.dongle_ok && up && acked_once && !h.lost;
            if let Some(r) = self.relink.get_mut(k) {
                if l.connected && !l.link_ok {
                    *r = true;
                } else if *r && l.link_ok {
                    // Back after a loss: the Crazyflie may have rebooted; set it up again.
                    *r = false;
                    if let Some(s) = self.services.get_mut(k) {
                        s.restart();
                    }
                }
            }
            l.quality = if self.dongle_ok { h.quality } else { 0.0 };
            l.rssi_dbm = h.rssi_dbm;
        }
        let uavs = &self.uav_of_link;
        let local = &self.local;
        shared.links.update(|all| {
            for (k, &u) in uavs.iter().enumerate() {
                if let (Some(dst), Some(src)) = (all.get_mut(u), local.get(k)) {
                    *dst = *src;
                }
            }
        });
    }
}

/// If `ld` is the telemetry block ([`TELEMETRY_BLOCK_ID`]: `pm.vbat` f32, `supervisor.info`
/// u16), update the battery voltage and supervisor bits of `l`.
pub fn apply_telemetry(ld: &radio::crtp::log::LogData, l: &mut UavLink) {
    if ld.block_id != TELEMETRY_BLOCK_ID {
        return;
    }
    let v = ld.value_bytes();
    let vbat = v
        .get(0..4)
        .and_then(|b| <[u8; 4]>::try_from(b).ok())
        .map(f32::from_le_bytes);
    let sup = v
        .get(4..6)
        .and_then(|b| <[u8; 2]>::try_from(b).ok())
        .map(u16::from_le_bytes);
    if let Some(vb) = vbat.filter(|x| x.is_finite()) {
        l.battery_v = Some(f64::from(vb));
    }
    if sup.is_some() {
        l.supervisor = sup;
    }
}

/// Why a radio core could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RuntimeRadioError {
    /// The scheduler refused a link.
    #[error("radio scheduler: {0}")]
    Link(radio::link::LinkError),
    /// An encoder failed.
    #[error("{0}")]
    Encode(EncodeError),
}

/// Continuous work after which a radio thread sleeps for [`BUSY_BREAK`].
const BUSY_BREAK_AFTER: Duration = Duration::from_millis(2);
/// The break a busy radio thread takes.
const BUSY_BREAK: std::time::Duration = std::time::Duration::from_micros(100);

/// The radio thread body: service until stopped; when idle, wait for the doorbell (new batch,
/// kill) at most 1 ms. On stop, flush for up to 50 ms so the last setpoints go out.
pub fn run_radio_thread<B: UsbBackend>(
    mut core: RadioCore<B>,
    shared: &Shared,
    clock: &dyn Clock,
) -> RadioCounters {
    let idle_wait = Duration::from_millis(1);
    let mut busy_since: Option<Instant> = None;
    while !shared.stopping() {
        let worked = core.service(shared, clock);
        if worked {
            // Never run back to back for long: under SCHED_FIFO that would starve the rest of
            // the machine (operator, recorder). Real USB transfers block; an instant backend not.
            let now = clock.now();
            let since = *busy_since.get_or_insert(now);
            if now - since >= BUSY_BREAK_AFTER {
                std::thread::sleep(BUSY_BREAK);
                busy_since = None;
            }
            continue;
        }
        busy_since = None;
        {
            if let Some(b) = shared.radio_bell(core.index) {
                b.wait(if core.dongle_ok() {
                    idle_wait
                } else {
                    Duration::from_millis(20)
                });
            }
        }
    }
    let until = clock.now() + Duration::from_millis(50);
    while clock.now() < until && core.service(shared, clock) {}
    core.counters()
}
