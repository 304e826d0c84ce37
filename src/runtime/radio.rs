//! The radio side of the daemon: [`RadioCore`], one per lane (a Crazyradio with its scheduler,
//! or the `udp://` peers — anything behind `radio::link::CrtpLink`). It acts on the kill switch
//! directly (unicast + broadcast emergency stop ahead of anything else, so a stuck control thread
//! cannot delay a kill), drops batches older than the newest kill and hands the rest to the lane,
//! runs the Crazyflie services at connect on every link ([`super::services`]), carries out one
//! transfer per [`RadioCore::service`], turns the downlink into console lines and telemetry, sets
//! a Crazyflie up again when its link comes back, and publishes its links' status.
//! [`RadioShell`] is the thread's loop body.

use std::sync::Arc;

use flockd_core::station::uplink::{estop_frames, motors_off_frame};
use flockd_core::station::{LinkStatus, RadioBatch};
use flocktime::{Clock, Duration, Instant};
use radio::crtp::intent::ProtocolVersion;
use radio::crtp::{dispatch::Downlink, CrtpPacket};
use radio::link::scheduler::Class;
use radio::link::{CrtpLink, Frame};

use super::fwlog::{BlockState, CustomBlocks, FwLogMsg, FwLogTx};
use super::services::LinkServices;
pub use super::services::TELEMETRY_BLOCK_ID;
use super::shell::{Shell, Wake};
use super::toc_cache::TocCache;
use super::wires::{Doorbell, RadioPorts};

/// How often a radio core publishes link status.
pub const LINK_PUBLISH_PERIOD: Duration = Duration::from_millis(2);

/// How long an idle radio thread waits for its doorbell.
const IDLE_WAIT: Duration = Duration::from_millis(1);
/// How long a radio thread whose transport is gone waits.
const DEAD_WAIT: Duration = Duration::from_millis(20);

/// Counters of one radio core.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RadioCounters {
    /// Transfers carried out.
    pub transfers: u64,
    /// Transfers that failed.
    pub errors: u64,
    /// Batches taken.
    pub batches: u64,
    /// Batches dropped because they predate a kill.
    pub stale_batches: u64,
    /// Frames the lane refused (queue full, no such link).
    pub refused: u64,
    /// Emergency stops started (kill epochs acted on).
    pub kills: u64,
    /// Console lines logged.
    pub console_lines: u64,
}

/// Why a radio core could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RuntimeRadioError {
    /// The emergency-stop frames do not encode (a bug).
    #[error("emergency stop does not encode: {0}")]
    Encode(radio::crtp::CrtpError),
}

/// One lane's radio loop state.
///
/// A kill sends every link its own e-stop form (by its CRTP protocol version) and the legacy
/// form as a broadcast (unicast too on a dongle that cannot broadcast).
pub struct RadioCore<L: CrtpLink> {
    index: usize,
    lane: L,
    names: Vec<String>,
    batch_seen: u64,
    batch: RadioBatch,
    kill_seen: u64,
    /// Per link: the unicast e-stop in the form its firmware obeys (the legacy localization
    /// form, which every firmware since 2020 accepts, until its protocol version is known).
    estops: Vec<Frame>,
    estop_legacy: Frame,
    motors_off: Frame,
    local: Vec<LinkStatus>,
    console: Vec<String>,
    last_publish: Option<Instant>,
    counters: RadioCounters,
    services: Vec<LinkServices>,
    relink: Vec<bool>,
    was_ok: Vec<bool>,
    /// Robot index of each link, and where `firmware_logging` samples go.
    fwlog: Option<(Vec<u16>, FwLogTx)>,
}

impl<L: CrtpLink> std::fmt::Debug for RadioCore<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RadioCore")
            .field("index", &self.index)
            .field("links", &self.names)
            .field("counters", &self.counters)
            .finish()
    }
}

impl<L: CrtpLink> RadioCore<L> {
    /// Radio lane `index` over `lane`, whose link k flies robot `names[k]`.
    pub fn new(index: usize, lane: L, names: Vec<String>) -> Result<Self, RuntimeRadioError> {
        let n = lane.links();
        let (_, estop_legacy) =
            estop_frames(ProtocolVersion::LATEST).map_err(RuntimeRadioError::Encode)?;
        Ok(RadioCore {
            index,
            lane,
            names,
            batch_seen: 0,
            batch: RadioBatch::with_links(n),
            kill_seen: 0,
            estops: vec![estop_legacy; n],
            estop_legacy,
            motors_off: motors_off_frame().map_err(RuntimeRadioError::Encode)?,
            local: vec![LinkStatus::default(); n],
            console: vec![String::new(); n],
            last_publish: None,
            counters: RadioCounters::default(),
            services: Vec::new(),
            relink: vec![false; n],
            was_ok: vec![false; n],
            fwlog: None,
        })
    }

    /// Run the Crazyflie services at connect on every link (log reset, TOCs through `cache`,
    /// `params[k]` written by name, the telemetry block; see [`super::services`]). Without this
    /// call no services run (battery and supervisor stay unknown).
    pub fn with_services(mut self, cache: Arc<TocCache>, params: Vec<Vec<(String, f64)>>) -> Self {
        self.services = self
            .names
            .iter()
            .zip(params.into_iter().chain(std::iter::repeat(Vec::new())))
            .map(|(name, p)| LinkServices::new(name, p, Arc::clone(&cache)))
            .collect();
        self
    }

    /// Stream `blocks[k]` (`firmware_logging`) from link k, whose robot index is `uavs[k]`, and
    /// hand the samples, starts and refusals to `tx`. Call after [`Self::with_services`].
    pub fn with_firmware_logging(
        mut self,
        blocks: Vec<Vec<crate::config::fwlog::LogBlockSpec>>,
        uavs: Vec<u16>,
        tx: FwLogTx,
    ) -> Self {
        let services = std::mem::take(&mut self.services);
        self.services = services
            .into_iter()
            .zip(blocks.into_iter().chain(std::iter::repeat(Vec::new())))
            .map(|(s, b)| s.with_blocks(CustomBlocks::new(b)))
            .collect();
        self.fwlog = Some((uavs, tx));
        self
    }

    /// Hand on the block starts and refusals of link `k`'s services.
    fn block_changes(&mut self, k: usize, now: Instant) {
        let (Some(s), Some((uavs, tx))) = (self.services.get_mut(k), self.fwlog.as_ref()) else {
            return;
        };
        let uav = uavs.get(k).copied().unwrap_or(u16::MAX);
        for (topic, st) in s.take_block_changes() {
            match st {
                BlockState::Started => tx.send(FwLogMsg::Started {
                    uav,
                    topic,
                    at: now,
                }),
                BlockState::Refused(why) => tx.send(FwLogMsg::Refused {
                    uav,
                    topic,
                    why,
                    at: now,
                }),
                BlockState::Waiting => {}
            }
        }
    }

    /// The services of link `link`, if running.
    pub fn services(&self, link: usize) -> Option<&LinkServices> {
        self.services.get(link)
    }

    /// The lane.
    pub fn lane(&self) -> &L {
        &self.lane
    }

    /// The lane, mutably (tests reach an emulated dongle through it).
    pub fn lane_mut(&mut self) -> &mut L {
        &mut self.lane
    }

    /// The lane back.
    pub fn into_lane(self) -> L {
        self.lane
    }

    /// Counters.
    pub fn counters(&self) -> RadioCounters {
        self.counters
    }

    /// The transport still answers.
    pub fn alive(&self) -> bool {
        self.lane.alive()
    }

    /// With nothing to do at `now`: how long to wait for the doorbell before servicing again.
    /// [`IDLE_WAIT`] while a link's services at connect are under way (their replies must be
    /// read promptly), else what the lane allows (its default: [`IDLE_WAIT`]). Link status is
    /// published when it services, so an idle lane publishes that often (its link-lost
    /// timeouts are hundreds of ms).
    pub fn idle_wait(&self, now: Instant) -> Duration {
        if self.services.iter().any(|s| !s.idle()) {
            return IDLE_WAIT;
        }
        self.lane.idle_wait(now).unwrap_or(IDLE_WAIT)
    }

    /// The link status last published, link `k`.
    pub fn link(&self, k: usize) -> Option<&LinkStatus> {
        self.local.get(k)
    }

    fn check_kill(&mut self, epoch: u64) {
        if epoch == self.kill_seen {
            return;
        }
        self.kill_seen = epoch;
        self.counters.kills += 1;
        match self
            .lane
            .emergency_stop(&self.estops, &self.estop_legacy, Some(&self.motors_off))
        {
            Err(e) => {
                tracing::error!(radio = self.index, epoch, error = %e, "emergency stop not queued (a radio node's lane sends it again until confirmed)")
            }
            Ok(()) => tracing::warn!(
                radio = self.index,
                epoch,
                "emergency stop sent to every Crazyflie"
            ),
        }
    }

    fn take_batch(&mut self, ports: &RadioPorts) {
        if !ports
            .batch
            .read_if_newer(&mut self.batch_seen, &mut self.batch)
        {
            return;
        }
        if self.batch.kill_epoch < self.kill_seen {
            self.counters.stale_batches += 1;
            return;
        }
        self.counters.batches += 1;
        let mut refused = 0;
        for (k, ((sp, pose), cmd)) in self
            .batch
            .setpoints
            .iter()
            .zip(&self.batch.poses)
            .zip(&self.batch.commands)
            .enumerate()
        {
            if let Some(f) = sp {
                refused += u64::from(self.lane.send(k, Class::Setpoint, f).is_err());
            }
            if let Some(f) = pose {
                refused += u64::from(self.lane.send(k, Class::Pose, f).is_err());
            }
            if let Some(f) = cmd {
                refused += u64::from(self.lane.send(k, Class::Param, f).is_err());
            }
        }
        if !self.batch.broadcasts.is_empty() {
            refused += u64::from(self.lane.broadcast(&self.batch.broadcasts).is_err());
        }
        // A radio node's lane keeps them for its node; a local lane ignores them.
        for (k, will) in self.batch.wills.iter().enumerate() {
            self.lane.set_will(k, *will);
        }
        self.counters.refused += refused;
    }

    fn pump_services(&mut self, now: Instant) {
        for k in 0..self.services.len() {
            let Some(s) = self.services.get_mut(k) else {
                continue;
            };
            if s.idle() {
                continue;
            }
            let polled = s.poll(now);
            if self.fwlog.is_some() {
                self.block_changes(k, now);
            }
            let Some(p) = polled else { continue };
            match p.to_frame() {
                Ok(f) => {
                    if let Err(e) = self.lane.send(k, Class::Param, &f) {
                        tracing::debug!(radio = self.index, link = k, error = %e, "service request not queued (retried later)");
                    }
                }
                Err(e) => {
                    tracing::warn!(radio = self.index, error = %e, "service request does not encode")
                }
            }
        }
    }

    /// One step at `now`: act on a new kill, take a new batch, run the services, carry out at
    /// most one transfer and handle its downlink, publish link status when due. Returns true if
    /// a transfer was made.
    pub fn service(&mut self, now: Instant, ports: &RadioPorts) -> bool {
        self.check_kill(ports.kill.epoch());
        self.take_batch(ports);
        if !self.lane.alive() {
            self.publish(ports, now, true);
            return false;
        }
        self.pump_services(now);
        let polled = self.lane.poll(now);
        if !polled.worked {
            self.publish(ports, now, false);
            return false;
        }
        self.counters.transfers += 1;
        if let Some(l) = polled.estop_sent.and_then(|k| self.local.get_mut(k)) {
            l.estops_acked = l.estops_acked.saturating_add(1);
        }
        if let Some(e) = polled.error {
            self.counters.errors += 1;
            if polled.failover {
                tracing::warn!(
                    radio = self.index,
                    error = %e,
                    "failsafe: dongle failed; its links moved to the spare dongle"
                );
            } else if e.is_gone() {
                tracing::error!(radio = self.index, error = %e, "dongle lost: its links are lost");
            }
        }
        if let Some((link, frame)) = polled.downlink {
            self.on_downlink(link, &frame, now);
        }
        self.publish(ports, now, false);
        true
    }

    fn on_downlink(&mut self, link: usize, frame: &Frame, now: Instant) {
        let Ok(d) = CrtpPacket::parse(frame.bytes()).and_then(|p| Downlink::decode(&p)) else {
            return;
        };
        if let Some(s) = self.services.get_mut(link) {
            s.on_downlink(&d);
        }
        if self.fwlog.is_some() {
            self.block_changes(link, now);
        }
        match d {
            Downlink::Console(t) => {
                let Some(buf) = self.console.get_mut(link) else {
                    return;
                };
                buf.push_str(&String::from_utf8_lossy(t.text.as_bytes()));
                while let Some(pos) = buf.find('\n') {
                    let line: String = buf.drain(..=pos).collect();
                    let name = self.names.get(link).map_or("?", String::as_str);
                    tracing::info!(cf = name, "console: {}", line.trim_end());
                    self.counters.console_lines += 1;
                }
                if buf.len() > 512 {
                    buf.clear();
                }
            }
            Downlink::LogData(ld) if ld.block_id == TELEMETRY_BLOCK_ID => {
                if let Some(l) = self.local.get_mut(link) {
                    apply_telemetry(&ld, l);
                }
            }
            Downlink::LogData(ld) => {
                let (Some(s), Some((uavs, tx))) = (self.services.get(link), self.fwlog.as_ref())
                else {
                    return;
                };
                let uav = uavs.get(link).copied().unwrap_or(u16::MAX);
                if let Some(sample) = s.blocks().decode(&ld, uav, now) {
                    tx.send(FwLogMsg::Sample(sample));
                }
            }
            _ => {}
        }
    }

    fn publish(&mut self, ports: &RadioPorts, now: Instant, force: bool) {
        if !force
            && self
                .last_publish
                .is_some_and(|t| now - t < LINK_PUBLISH_PERIOD)
        {
            return;
        }
        self.last_publish = Some(now);
        let alive = self.lane.alive();
        for (k, l) in self.local.iter_mut().enumerate() {
            let h = self.lane.health(k, now);
            l.connected = l.connected || h.up;
            l.link_ok = alive && h.up && !h.lost;
            l.radio_gone = !alive;
            l.on_spare = self.lane.failovers() > 0;
            let (Some(relink), Some(was_ok)) = (self.relink.get_mut(k), self.was_ok.get_mut(k))
            else {
                continue;
            };
            if l.connected && !l.link_ok {
                *relink = true;
            }
            if l.link_ok && !*was_ok {
                // Back after a loss (the Crazyflie may have rebooted), or first contact after the
                // services gave up or spent tries unanswered (on a link that was not there yet,
                // e.g. a radio node that started after the daemon): set it up again.
                if let Some(s) = self.services.get_mut(k) {
                    if *relink || s.idle() || s.unanswered() {
                        s.restart();
                    }
                }
                *relink = false;
            }
            *was_ok = l.link_ok;
            l.quality = if alive { h.quality } else { 0.0 };
            l.rssi_dbm = h.rssi_dbm;
            l.silent_ms = u32::try_from(h.silent.as_millis()).unwrap_or(u32::MAX);
            let proto = self.services.get(k).and_then(|s| s.proto());
            if proto.map(|p| p.0) != l.proto {
                // Its e-stop in the form its firmware obeys (crtp-crazyradio.md §0.4: the
                // supervisor port only from protocol 12), chosen as cflib chooses it.
                let form = proto
                    .and_then(|p| estop_frames(p).ok())
                    .map_or(self.estop_legacy, |f| f.0);
                if let Some(e) = self.estops.get_mut(k) {
                    *e = form;
                }
            }
            l.proto = proto.map(|p| p.0);
        }
        ports.links.publish(&self.local);
    }
}

/// If `ld` is the telemetry block ([`TELEMETRY_BLOCK_ID`]), update the battery voltage and
/// supervisor bits of `l`. Its layouts, told apart by length: `pm.vbat` f32 then
/// `supervisor.info` u16 (6 bytes); `pm.vbat` then `sys.canfly`, `sys.isFlying`,
/// `sys.isTumbled` u8 (7 bytes, 2023.02: no supervisor state machine, no arming), turned into
/// the bitfield's layout as armed and auto-armed plus bits 3-5 (can fly, flying, tumbled:
/// `bitcraze/crazyflie-firmware@2023.06:src/modules/src/supervisor.c` `updateLogData`
/// ~l.289-307); `pm.vbat` alone (4 bytes: the supervisor stays unknown).
pub fn apply_telemetry(ld: &radio::crtp::log::LogData, l: &mut LinkStatus) {
    if ld.block_id != TELEMETRY_BLOCK_ID {
        return;
    }
    let v = ld.value_bytes();
    let vbat = v
        .get(0..4)
        .and_then(|b| <[u8; 4]>::try_from(b).ok())
        .map(f32::from_le_bytes);
    let sup = match v.get(4..) {
        Some(&[a, b]) => Some(u16::from_le_bytes([a, b])),
        Some(&[can_fly, flying, tumbled]) => {
            let bit = |x: u8, k: u16| u16::from(x != 0) << k;
            Some(1 << 1 | 1 << 2 | bit(can_fly, 3) | bit(flying, 4) | bit(tumbled, 5))
        }
        _ => None,
    };
    if let Some(vb) = vbat.filter(|x| x.is_finite()) {
        l.battery_v = Some(f64::from(vb));
    }
    if sup.is_some() {
        l.supervisor = sup;
    }
    l.telemetry = l.telemetry.wrapping_add(1);
    l.telemetry_ts_ms = ld.timestamp_ms;
}

/// A radio thread's loop body: service the core; after a transfer run again at once, otherwise
/// wait for the doorbell (new batch, kill) at most 1 ms (20 ms once the dongle is gone).
pub struct RadioShell<L: CrtpLink> {
    core: RadioCore<L>,
    ports: RadioPorts,
    clock: Arc<dyn Clock>,
}

impl<L: CrtpLink> std::fmt::Debug for RadioShell<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.core.fmt(f)
    }
}

impl<L: CrtpLink> RadioShell<L> {
    /// The shell around `core`, reading `clock`.
    pub fn new(core: RadioCore<L>, ports: RadioPorts, clock: Arc<dyn Clock>) -> Self {
        RadioShell { core, ports, clock }
    }

    /// The core.
    pub fn core(&self) -> &RadioCore<L> {
        &self.core
    }

    /// The core, mutably.
    pub fn core_mut(&mut self) -> &mut RadioCore<L> {
        &mut self.core
    }

    /// Its clock.
    pub fn clock(&self) -> &Arc<dyn Clock> {
        &self.clock
    }

    /// The core back.
    pub fn into_core(self) -> RadioCore<L> {
        self.core
    }

    /// After a stop: keep servicing for up to 50 ms so the last setpoints go out.
    pub fn flush(&mut self) {
        let until = self.clock.now() + Duration::from_millis(50);
        while self.clock.now() < until && self.core.service(self.clock.now(), &self.ports) {}
    }
}

impl<B: radio::dongle::UsbBackend> RadioShell<radio::link::DongleLane<B>> {
    /// The dongle's driver (tests reach the emulated backend through it).
    pub fn radio_mut(&mut self) -> &mut radio::dongle::Crazyradio<B> {
        self.core.lane_mut().radio_mut()
    }

    /// The dongle still answers.
    pub fn dongle_ok(&self) -> bool {
        self.core.alive()
    }

    /// The services of link `k`, if running.
    pub fn services(&self, k: usize) -> Option<&LinkServices> {
        self.core.services(k)
    }
}

impl<L: CrtpLink> Shell for RadioShell<L> {
    fn step(&mut self, _rung: bool) -> Wake {
        let now = self.clock.now();
        if self.core.service(now, &self.ports) {
            return Wake::At(self.clock.now());
        }
        let wait = if self.core.alive() {
            self.core.idle_wait(now)
        } else {
            DEAD_WAIT
        };
        Wake::BellOrAt(now + wait)
    }

    fn bell(&self) -> &Doorbell {
        &self.ports.bell
    }
}
