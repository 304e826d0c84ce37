//! Crazyflie services at connect, per link, as a pure state machine ([`LinkServices`]): the CRTP
//! protocol version (platform port 13 ch 1, as cflib asks it; the daemon picks version-dependent
//! forms by it and preflight refuses a Crazyflie that never answers), log reset, log TOC info (v2), the TOC items unless the [`TocCache`] holds a TOC with that CRC, then
//! (when the config sets `firmware_params`) the param TOC the same way and one set-by-name per
//! parameter with the TOC's type, then the telemetry log block
//! ([`TELEMETRY_BLOCK_ID`]: `pm.vbat` as float, then `supervisor.info` as u16, or on firmware
//! without it (2023.02) `sys.canfly`, `sys.isFlying`, `sys.isTumbled` as u8) created and started at
//! [`TELEMETRY_PERIOD_MS`], then each `firmware_logging` block created and started
//! ([`super::fwlog`]; a refused block is reported and skipped, the others still run). One request is outstanding at a time (TOC items: up to
//! [`TOC_WINDOW`], matched by index); [`LinkServices::poll`] hands out the next packet to queue as
//! param/log traffic, or the same one again after [`SERVICE_RETRY`] without its reply (replies
//! are lost when the link drops), and gives up after [`SERVICE_TRIES`] tries, saying so in the
//! log. Nothing here blocks control.

use std::sync::Arc;

use flocktime::{Duration, Instant};
use radio::crtp::dispatch::Downlink;
use radio::crtp::intent::ProtocolVersion;
use radio::crtp::log::{LogCommand, LogControl, LogControlReply, LogType, LogVar, LogVarList};
use radio::crtp::param::{ParamSetByName, ParamTypeByte, ParamValue, ParamValueType, RawValue};
use radio::crtp::platform::{VersionQuery, VersionReply, VersionRequest};
use radio::crtp::text::NamePair;
use radio::crtp::toc::{TocPort, TocReply, TocRequest};
use radio::crtp::{CrtpError, CrtpPacket, FwStatus, Message, Payload};

use super::fwlog::{BlockRefusal, BlockState, CustomBlocks};
use super::toc_cache::{CachedToc, TocCache, TocEntry};

/// Log block id the daemon uses for its telemetry block (`pm.vbat` as float, then
/// `supervisor.info` as u16, or `sys.canfly`, `sys.isFlying`, `sys.isTumbled` as u8 where the
/// firmware has no `supervisor.info`; `pm.vbat` alone where it has neither). A log-data packet
/// with this id updates the battery and supervisor status of the UAV
/// (`super::radio::apply_telemetry` tells the layouts apart by length).
pub const TELEMETRY_BLOCK_ID: u8 = 0x42;

/// Resend a request after this long without its reply.
pub const SERVICE_RETRY: Duration = Duration::from_millis(200);
/// Give up a request after this many sends.
pub const SERVICE_TRIES: u32 = 5;
/// TOC item requests outstanding at once (replies are matched by index).
pub const TOC_WINDOW: usize = 4;
/// Period of the telemetry block, ms.
pub const TELEMETRY_PERIOD_MS: u16 = 100;

/// Where the connect sequence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceStep {
    /// Asking the CRTP protocol version.
    Version,
    /// Deleting all log blocks.
    LogReset,
    /// Asking for the log TOC's count and CRC.
    LogInfo,
    /// Fetching log TOC items.
    LogItems,
    /// Asking for the param TOC's count and CRC.
    ParamInfo,
    /// Fetching param TOC items.
    ParamItems,
    /// Writing `firmware_params`.
    SetParams,
    /// Creating the telemetry block.
    CreateBlock,
    /// Starting it.
    StartBlock,
    /// Creating `firmware_logging` block k.
    CreateLog(u8),
    /// Starting block k.
    StartLog(u8),
    /// Telemetry is streaming.
    Done,
    /// Gave up (see the log).
    Failed(FailedStep),
}

/// The step a failed sequence gave up in (a copy of [`ServiceStep`] without `Done`/`Failed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailedStep {
    /// See [`ServiceStep::Version`].
    Version,
    /// See [`ServiceStep::LogReset`].
    LogReset,
    /// See [`ServiceStep::LogInfo`].
    LogInfo,
    /// See [`ServiceStep::LogItems`].
    LogItems,
    /// See [`ServiceStep::ParamInfo`].
    ParamInfo,
    /// See [`ServiceStep::ParamItems`].
    ParamItems,
    /// See [`ServiceStep::SetParams`].
    SetParams,
    /// See [`ServiceStep::CreateBlock`].
    CreateBlock,
    /// See [`ServiceStep::StartBlock`].
    StartBlock,
}

/// Counters of one link's services.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ServiceCounters {
    /// Requests handed out (first sends and retries).
    pub sent: u64,
    /// Retries.
    pub retries: u64,
    /// TOC item requests (first sends).
    pub toc_item_requests: u64,
    /// TOCs taken from the cache.
    pub cache_hits: u64,
    /// Parameters the Crazyflie accepted.
    pub params_set: u64,
    /// Parameters refused or unknown.
    pub params_failed: u64,
}

#[derive(Debug, Default)]
struct Fetch {
    crc32: u32,
    count: u16,
    /// Received entries by index.
    got: Vec<Option<TocEntry>>,
    received: usize,
    /// Next index never requested.
    next_index: u16,
    /// Item requests in flight (index in `pkt`'s place).
    inflight: Vec<Pending>,
    toc: Option<CachedToc>,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    pkt: CrtpPacket,
    sent_at: Instant,
    tries: u32,
}

impl Pending {
    fn new(pkt: CrtpPacket, now: Instant) -> Self {
        Pending {
            pkt,
            sent_at: now,
            tries: 1,
        }
    }
    /// `None`: not due. `Some(Err)`: out of tries. `Some(Ok)`: resend it now.
    fn retry(&mut self, now: Instant) -> Option<Result<CrtpPacket, ()>> {
        if now - self.sent_at < SERVICE_RETRY {
            return None;
        }
        if self.tries >= SERVICE_TRIES {
            return Some(Err(()));
        }
        self.tries += 1;
        self.sent_at = now;
        Some(Ok(self.pkt))
    }
}

/// The connect sequence of one link.
#[derive(Debug)]
pub struct LinkServices {
    name: String,
    params: Vec<(String, f64)>,
    param_next: usize,
    cache: Arc<TocCache>,
    step: ServiceStep,
    pending: Option<Pending>,
    proto: Option<ProtocolVersion>,
    log: Fetch,
    param: Fetch,
    counters: ServiceCounters,
    blocks: CustomBlocks,
    /// Block state changes not yet taken by [`LinkServices::take_block_changes`].
    block_changes: Vec<(u8, BlockState)>,
}

fn packet<M: Message>(m: &M) -> Option<CrtpPacket> {
    m.to_packet().ok()
}

/// `v` as a value of param type `ty` (integers rounded; `None` out of range).
pub fn param_value(ty: ParamValueType, v: f64) -> Option<ParamValue> {
    let r = v.round();
    let int = |lo: f64, hi: f64| (v.is_finite() && r >= lo && r <= hi).then_some(r);
    Some(match ty {
        ParamValueType::F32 => ParamValue::F32(v as f32),
        ParamValueType::F64 => ParamValue::F64(v),
        ParamValueType::I8 => ParamValue::I8(int(-128.0, 127.0)? as i8),
        ParamValueType::I16 => ParamValue::I16(int(-32768.0, 32767.0)? as i16),
        ParamValueType::I32 => ParamValue::I32(int(-2_147_483_648.0, 2_147_483_647.0)? as i32),
        ParamValueType::U8 => ParamValue::U8(int(0.0, 255.0)? as u8),
        ParamValueType::U16 => ParamValue::U16(int(0.0, 65535.0)? as u16),
        ParamValueType::U32 => ParamValue::U32(int(0.0, 4_294_967_295.0)? as u32),
        _ => return None,
    })
}

impl LinkServices {
    /// The sequence for the Crazyflie `name` (for the log), writing `params` at connect.
    pub fn new(name: &str, params: Vec<(String, f64)>, cache: Arc<TocCache>) -> Self {
        LinkServices {
            name: name.to_owned(),
            params,
            param_next: 0,
            cache,
            step: ServiceStep::Version,
            pending: None,
            proto: None,
            log: Fetch::default(),
            param: Fetch::default(),
            counters: ServiceCounters::default(),
            blocks: CustomBlocks::default(),
            block_changes: Vec::new(),
        }
    }

    /// Also create and start these `firmware_logging` blocks after the telemetry block.
    pub fn with_blocks(mut self, blocks: CustomBlocks) -> Self {
        self.block_changes = Vec::with_capacity(blocks.len() * 2);
        self.blocks = blocks;
        self
    }

    /// The `firmware_logging` blocks.
    pub fn blocks(&self) -> &CustomBlocks {
        &self.blocks
    }

    /// Block state changes (started, refused) since the last call, in order.
    pub fn take_block_changes(&mut self) -> std::vec::Drain<'_, (u8, BlockState)> {
        self.block_changes.drain(..)
    }

    fn block_done(&mut self, k: u8, s: BlockState) {
        self.blocks.set_state(usize::from(k), s);
        self.block_changes.push((k, s));
        if let (BlockState::Refused(why), Some((spec, _))) = (s, self.blocks.get(usize::from(k))) {
            let text = super::fwlog::refusal_text(&self.name, spec, why);
            tracing::warn!(cf = %self.name, topic = %spec.topic, "{text}");
        }
        self.advance(self.after_block(k));
    }

    fn after_block(&self, k: u8) -> ServiceStep {
        let next = k.saturating_add(1);
        if usize::from(next) < self.blocks.len() {
            ServiceStep::CreateLog(next)
        } else {
            ServiceStep::Done
        }
    }

    /// Where it is.
    pub fn step(&self) -> ServiceStep {
        self.step
    }

    /// Counters.
    pub fn counters(&self) -> ServiceCounters {
        self.counters
    }

    /// The Crazyflie's CRTP protocol version, once it answered.
    pub fn proto(&self) -> Option<ProtocolVersion> {
        self.proto
    }

    /// The log TOC, once known.
    pub fn log_toc(&self) -> Option<&CachedToc> {
        self.log.toc.as_ref()
    }

    /// Start over (after a reconnect: the Crazyflie may have rebooted).
    pub fn restart(&mut self) {
        self.step = ServiceStep::Version;
        self.pending = None;
        self.proto = None;
        self.param_next = 0;
        self.log = Fetch::default();
        self.param = Fetch::default();
        self.blocks.restart();
    }

    /// True while still asking for the protocol version, the first step, after retries: the
    /// Crazyflie has not answered at all (its link may not have been there yet).
    pub fn unanswered(&self) -> bool {
        matches!(self.step, ServiceStep::Version) && self.counters.retries > 0
    }

    /// True once finished or given up (nothing more to send).
    pub fn idle(&self) -> bool {
        matches!(self.step, ServiceStep::Done | ServiceStep::Failed(_))
    }

    /// The packet to queue now, if any: the next request, or a retry of the outstanding one.
    pub fn poll(&mut self, now: Instant) -> Option<CrtpPacket> {
        if self.idle() {
            return None;
        }
        if matches!(self.step, ServiceStep::LogItems | ServiceStep::ParamItems) {
            return self.poll_items(now);
        }
        if let Some(p) = self.pending.as_mut() {
            let r = p.retry(now);
            return self.retried(r);
        }
        let pkt = self.request()?;
        self.pending = Some(Pending::new(pkt, now));
        self.counters.sent += 1;
        Some(pkt)
    }

    fn retried(&mut self, r: Option<Result<CrtpPacket, ()>>) -> Option<CrtpPacket> {
        match r? {
            Ok(p) => {
                self.counters.sent += 1;
                self.counters.retries += 1;
                tracing::debug!(cf = %self.name, step = ?self.step, "service request retried");
                Some(p)
            }
            Err(()) => {
                let step = self.step;
                if let ServiceStep::CreateLog(k) | ServiceStep::StartLog(k) = step {
                    self.block_done(k, BlockState::Refused(BlockRefusal::NoReply));
                    return None;
                }
                self.fail(&format!("no reply after {SERVICE_TRIES} tries in {step:?}"));
                None
            }
        }
    }

    /// Item requests: a due retry first, else a new index while fewer than [`TOC_WINDOW`] are
    /// in flight.
    fn poll_items(&mut self, now: Instant) -> Option<CrtpPacket> {
        let due = self
            .fetch()
            .1
            .inflight
            .iter_mut()
            .find_map(|p| p.retry(now));
        if let Some(r) = due {
            return self.retried(Some(r));
        }
        let (port, f) = self.fetch();
        if f.inflight.len() >= TOC_WINDOW || f.next_index >= f.count {
            return None;
        }
        let index = f.next_index;
        let pkt = port.packet(&TocRequest::Item { index }).ok()?;
        f.next_index += 1;
        f.inflight.push(Pending::new(pkt, now));
        self.counters.toc_item_requests += 1;
        self.counters.sent += 1;
        Some(pkt)
    }

    fn fail(&mut self, why: &str) {
        let s = match self.step {
            ServiceStep::Version => FailedStep::Version,
            ServiceStep::LogReset => FailedStep::LogReset,
            ServiceStep::LogInfo => FailedStep::LogInfo,
            ServiceStep::LogItems => FailedStep::LogItems,
            ServiceStep::ParamInfo => FailedStep::ParamInfo,
            ServiceStep::ParamItems => FailedStep::ParamItems,
            ServiceStep::SetParams => FailedStep::SetParams,
            ServiceStep::CreateBlock => FailedStep::CreateBlock,
            ServiceStep::StartBlock => FailedStep::StartBlock,
            ServiceStep::CreateLog(_)
            | ServiceStep::StartLog(_)
            | ServiceStep::Done
            | ServiceStep::Failed(_) => return,
        };
        tracing::warn!(cf = %self.name, step = ?s, "Crazyflie services gave up: {why}; no battery/supervisor telemetry on this link");
        self.pending = None;
        if matches!(s, FailedStep::CreateBlock | FailedStep::StartBlock) && !self.blocks.is_empty()
        {
            // The log TOC is known: the firmware_logging blocks can still run.
            self.step = ServiceStep::CreateLog(0);
            return;
        }
        self.step = ServiceStep::Failed(s);
        for k in 0..self.blocks.len() {
            let st = BlockState::Refused(BlockRefusal::ServicesFailed);
            self.blocks.set_state(k, st);
            self.block_changes
                .push((u8::try_from(k).unwrap_or(u8::MAX), st));
        }
        if !self.blocks.is_empty() {
            tracing::warn!(cf = %self.name, topics = self.blocks.len(), "firmware_logging not started on this link: the services gave up before the log TOC was known");
        }
    }

    /// Build the request of the current step (moving past steps that need none).
    fn request(&mut self) -> Option<CrtpPacket> {
        loop {
            match self.step {
                ServiceStep::Version => {
                    return packet(&VersionRequest {
                        query: VersionQuery::ProtocolVersion,
                    })
                }
                ServiceStep::LogReset => return packet(&LogControl::Reset),
                ServiceStep::LogInfo => return TocPort::Log.packet(&TocRequest::Info).ok(),
                ServiceStep::ParamInfo => return TocPort::Param.packet(&TocRequest::Info).ok(),
                ServiceStep::LogItems | ServiceStep::ParamItems => return None,
                ServiceStep::SetParams => match self.set_param_packet() {
                    Ok(Some(p)) => return Some(p),
                    Ok(None) => self.step = ServiceStep::CreateBlock,
                    Err(()) => {
                        self.counters.params_failed += 1;
                        self.param_next += 1;
                    }
                },
                ServiceStep::CreateBlock => match self.create_packet() {
                    Ok(p) => return Some(p),
                    Err(why) => {
                        self.fail(why);
                        return None;
                    }
                },
                ServiceStep::StartBlock => {
                    return packet(&LogControl::Start {
                        block_id: TELEMETRY_BLOCK_ID,
                        period_10ms: (TELEMETRY_PERIOD_MS / 10) as u8,
                    })
                }
                ServiceStep::CreateLog(k) => {
                    let made = match self.log.toc.as_ref() {
                        Some(toc) => self.blocks.create_packet(usize::from(k), toc),
                        None => Err(BlockRefusal::NoReply),
                    };
                    match made {
                        Ok(p) => return Some(p),
                        Err(why) => self.block_done(k, BlockState::Refused(why)),
                    }
                }
                ServiceStep::StartLog(k) => match self.blocks.start_packet(usize::from(k)) {
                    Some(p) => return Some(p),
                    None => self.block_done(k, BlockState::Refused(BlockRefusal::NoReply)),
                },
                ServiceStep::Done | ServiceStep::Failed(_) => return None,
            }
        }
    }

    fn fetch(&mut self) -> (TocPort, &mut Fetch) {
        if matches!(self.step, ServiceStep::ParamInfo | ServiceStep::ParamItems) {
            (TocPort::Param, &mut self.param)
        } else {
            (TocPort::Log, &mut self.log)
        }
    }

    /// `Ok(None)`: no parameters left. `Err`: this one cannot be sent (logged).
    fn set_param_packet(&mut self) -> Result<Option<CrtpPacket>, ()> {
        let Some((full, v)) = self.params.get(self.param_next) else {
            return Ok(None);
        };
        let entry = self.param.toc.as_ref().and_then(|t| t.find(full));
        let Some(e) = entry else {
            tracing::warn!(cf = %self.name, param = %full, "firmware_params: no such parameter in the Crazyflie's TOC");
            return Err(());
        };
        let ty = ParamTypeByte(e.type_byte);
        let Some(value) = param_value(ty.value_type(), *v) else {
            tracing::warn!(cf = %self.name, param = %full, value = v, "firmware_params: value does not fit the parameter's type");
            return Err(());
        };
        let built: Result<CrtpPacket, CrtpError> = (|| {
            let names = NamePair::new(e.group.as_bytes(), e.name.as_bytes())?;
            ParamSetByName {
                names,
                type_byte: ParamTypeByte(e.type_byte & 0x0F),
                value: RawValue::from_value(value),
            }
            .to_packet()
        })();
        built.map(Some).map_err(|_| ())
    }

    fn create_packet(&self) -> Result<CrtpPacket, &'static str> {
        let toc = self.log.toc.as_ref().ok_or("no log TOC")?;
        let vbat = toc.find("pm.vbat").ok_or("no pm.vbat in the log TOC")?;
        let var = |e: &TocEntry, fetch_as: LogType| LogVar {
            storage: LogType::from(e.type_byte & 0x0F),
            fetch_as,
            ..LogVar::toc(e.index, fetch_as)
        };
        let mut vars = [var(vbat, LogType::F32); 4];
        let n = if let Some(sup) = toc.find("supervisor.info") {
            vars[1] = var(sup, LogType::U16);
            2
        } else if let (Some(c), Some(f), Some(t)) = (
            toc.find("sys.canfly"),
            toc.find("sys.isFlying"),
            toc.find("sys.isTumbled"),
        ) {
            // 2023.02: no supervisor bitfield, its three flags instead.
            vars[1] = var(c, LogType::U8);
            vars[2] = var(f, LogType::U8);
            vars[3] = var(t, LogType::U8);
            4
        } else {
            tracing::warn!(cf = %self.name, "no supervisor.info nor sys.canfly in the log TOC: battery telemetry only");
            1
        };
        let vars =
            LogVarList::new(vars.get(..n).unwrap_or(&[])).map_err(|_| "log block does not fit")?;
        packet(&LogControl::CreateV2 {
            block_id: TELEMETRY_BLOCK_ID,
            vars,
        })
        .ok_or("log block does not encode")
    }

    /// Feed one decoded downlink packet of this link.
    pub fn on_downlink(&mut self, d: &Downlink) {
        let items = matches!(self.step, ServiceStep::LogItems | ServiceStep::ParamItems);
        if self.pending.is_none() && !items {
            return;
        }
        match (self.step, d) {
            (
                ServiceStep::Version,
                Downlink::Version(VersionReply::ProtocolVersion { version }),
            ) => {
                let v = ProtocolVersion::from_reply(*version);
                tracing::info!(cf = %self.name, crtp_protocol = v.0, "Crazyflie answered its CRTP protocol version");
                self.proto = Some(v);
                self.advance(ServiceStep::LogReset);
            }
            (ServiceStep::LogReset, Downlink::LogControl(r)) if r.command == LogCommand::Reset => {
                self.advance(ServiceStep::LogInfo);
            }
            (ServiceStep::LogInfo, Downlink::Toc(TocPort::Log, TocReply::Info(i)))
            | (ServiceStep::ParamInfo, Downlink::Toc(TocPort::Param, TocReply::Info(i))) => {
                let (port, f) = self.fetch();
                f.crc32 = i.crc32;
                f.count = i.count;
                f.got = vec![None; usize::from(i.count)];
                if let Some(t) = self.cache.load(port, i.crc32) {
                    self.counters.cache_hits += 1;
                    tracing::debug!(cf = %self.name, ?port, crc = i.crc32, "TOC from cache");
                    self.fetch().1.toc = Some(t);
                    self.after_toc(port);
                } else if i.count == 0 {
                    self.finish_fetch(port);
                } else {
                    let next = if port == TocPort::Log {
                        ServiceStep::LogItems
                    } else {
                        ServiceStep::ParamItems
                    };
                    self.advance(next);
                }
            }
            (ServiceStep::LogItems, Downlink::Toc(TocPort::Log, r))
            | (ServiceStep::ParamItems, Downlink::Toc(TocPort::Param, r)) => {
                let (port, f) = self.fetch();
                match r {
                    TocReply::Item(it) => {
                        let Some(slot @ None) = f.got.get_mut(usize::from(it.index)) else {
                            return;
                        };
                        *slot = Some(TocEntry {
                            index: it.index,
                            type_byte: it.type_byte,
                            group: String::from_utf8_lossy(it.names.group()).into_owned(),
                            name: String::from_utf8_lossy(it.names.name()).into_owned(),
                        });
                        f.received += 1;
                        f.inflight.retain(|p| {
                            TocRequest::parse(p.pkt.data())
                                != Ok(TocRequest::Item { index: it.index })
                        });
                        if f.received >= usize::from(f.count) {
                            self.finish_fetch(port);
                        }
                    }
                    TocReply::ItemOutOfRange => {
                        let why = "the Crazyflie has fewer TOC items than its info said";
                        self.fail(why);
                    }
                    TocReply::Info(_) => {}
                }
            }
            (ServiceStep::SetParams, Downlink::ParamSetByName(r)) => {
                let Some((full, _)) = self.params.get(self.param_next) else {
                    return;
                };
                let same = full.split_once('.').is_some_and(|(g, n)| {
                    r.names.group() == g.as_bytes() && r.names.name() == n.as_bytes()
                });
                if !same {
                    return;
                }
                if r.status == FwStatus::Ok {
                    self.counters.params_set += 1;
                    tracing::info!(cf = %self.name, param = %full, "firmware parameter set");
                } else {
                    self.counters.params_failed += 1;
                    tracing::warn!(cf = %self.name, param = %full, status = ?r.status, "firmware parameter refused");
                }
                self.param_next += 1;
                self.pending = None;
            }
            (ServiceStep::CreateBlock, Downlink::LogControl(r))
                if is_reply(r, LogCommand::CreateV2) =>
            {
                if matches!(r.status, FwStatus::Ok | FwStatus::Exists) {
                    self.advance(ServiceStep::StartBlock);
                } else {
                    let why = format!("telemetry block refused: {:?}", r.status);
                    self.fail(&why);
                }
            }
            (ServiceStep::StartBlock, Downlink::LogControl(r))
                if is_reply(r, LogCommand::Start) =>
            {
                if r.status == FwStatus::Ok {
                    tracing::info!(cf = %self.name, "telemetry log block started");
                    let next = if self.blocks.is_empty() {
                        ServiceStep::Done
                    } else {
                        ServiceStep::CreateLog(0)
                    };
                    self.advance(next);
                } else {
                    let why = format!("telemetry block not started: {:?}", r.status);
                    self.fail(&why);
                }
            }
            (ServiceStep::CreateLog(k), Downlink::LogControl(r))
                if r.command == LogCommand::CreateV2
                    && r.block_id == super::fwlog::block_id(usize::from(k)) =>
            {
                if matches!(r.status, FwStatus::Ok | FwStatus::Exists) {
                    self.advance(ServiceStep::StartLog(k));
                } else {
                    let why = BlockRefusal::Firmware {
                        status: r.status,
                        starting: false,
                    };
                    self.block_done(k, BlockState::Refused(why));
                }
            }
            (ServiceStep::StartLog(k), Downlink::LogControl(r))
                if r.command == LogCommand::Start
                    && r.block_id == super::fwlog::block_id(usize::from(k)) =>
            {
                if r.status == FwStatus::Ok {
                    if let Some((spec, _)) = self.blocks.get(usize::from(k)) {
                        tracing::info!(cf = %self.name, topic = %spec.topic, rate_hz = spec.rate_hz, "firmware_logging block started");
                    }
                    self.block_done(k, BlockState::Started);
                } else {
                    let why = BlockRefusal::Firmware {
                        status: r.status,
                        starting: true,
                    };
                    self.block_done(k, BlockState::Refused(why));
                }
            }
            _ => {}
        }
    }

    fn advance(&mut self, to: ServiceStep) {
        self.step = to;
        self.pending = None;
    }

    fn finish_fetch(&mut self, port: TocPort) {
        let (_, f) = self.fetch();
        let items: Vec<TocEntry> = std::mem::take(&mut f.got).into_iter().flatten().collect();
        f.inflight.clear();
        let toc = CachedToc::new(port, f.crc32, items);
        if let Err(e) = self.cache.store(&toc) {
            tracing::warn!(cf = %self.name, error = %e, "TOC not cached");
        }
        self.fetch().1.toc = Some(toc);
        self.after_toc(port);
    }

    fn after_toc(&mut self, port: TocPort) {
        let next = match port {
            TocPort::Log if !self.params.is_empty() => ServiceStep::ParamInfo,
            TocPort::Log => ServiceStep::CreateBlock,
            TocPort::Param => ServiceStep::SetParams,
        };
        self.advance(next);
    }
}

fn is_reply(r: &LogControlReply, c: LogCommand) -> bool {
    r.command == c && r.block_id == TELEMETRY_BLOCK_ID
}

#[cfg(test)]
mod tests {
    use super::*;
    use radio::crtp::log::LogControlReply;
    use radio::crtp::toc::TocInfo;

    fn version_reply(v: i32) -> Downlink {
        Downlink::Version(VersionReply::ProtocolVersion { version: v })
    }

    /// A sequence past its version step (the Crazyflie answered protocol 12).
    fn answered(s: &mut LinkServices, t: Instant) {
        let q = s.poll(t).unwrap();
        assert_eq!(q.data(), &[0x00], "the version request comes first");
        s.on_downlink(&version_reply(12));
        assert_eq!(s.proto(), Some(ProtocolVersion(12)));
        assert_eq!(s.step(), ServiceStep::LogReset);
    }

    /// A sequence past its version, log reset and log TOC info (`count` items, `crc32`).
    fn to_log_info(s: &mut LinkServices, t: Instant, count: u16, crc32: u32) {
        answered(s, t);
        s.poll(t).unwrap();
        s.on_downlink(&reset_reply());
        s.poll(t).unwrap();
        s.on_downlink(&Downlink::Toc(
            TocPort::Log,
            TocReply::Info(TocInfo {
                count,
                crc32,
                log_limits: None,
            }),
        ));
    }

    /// A `firmware_logging` topic: stateEstimate.z at 50 Hz.
    fn height() -> crate::config::fwlog::LogBlockSpec {
        crate::config::fwlog::LogBlockSpec {
            topic: "height".into(),
            rate_hz: 50.0,
            period_10ms: 2,
            vars: vec!["stateEstimate.z".into()],
        }
    }

    #[test]
    fn a_crazyflie_that_never_answers_the_version_request_is_given_up() {
        let mut s = LinkServices::new("cf", Vec::new(), Arc::new(TocCache::new(None)));
        let t0 = Instant::from_millis(10);
        for k in 0..SERVICE_TRIES {
            assert!(s.poll(t0 + SERVICE_RETRY * k).is_some());
        }
        assert!(s.poll(t0 + SERVICE_RETRY * SERVICE_TRIES).is_none());
        assert_eq!(s.step(), ServiceStep::Failed(FailedStep::Version));
        assert_eq!(s.proto(), None);
    }

    fn reset_reply() -> Downlink {
        Downlink::LogControl(LogControlReply {
            command: LogCommand::Reset,
            block_id: 0,
            status: FwStatus::Ok,
        })
    }

    #[test]
    fn retries_after_200_ms_and_gives_up_after_the_last_try() {
        let mut s = LinkServices::new("cf", Vec::new(), Arc::new(TocCache::new(None)));
        let t0 = Instant::from_millis(10);
        answered(&mut s, Instant::from_millis(1));
        let first = s.poll(t0).unwrap();
        assert_eq!(first.data(), &[0x05]);
        assert!(s.poll(t0 + Duration::from_millis(199)).is_none());
        for k in 1..SERVICE_TRIES {
            let t = t0 + SERVICE_RETRY * k;
            assert_eq!(s.poll(t).map(|p| p.data().to_vec()), Some(vec![0x05]));
        }
        assert!(s.poll(t0 + SERVICE_RETRY * (SERVICE_TRIES + 1)).is_none());
        assert_eq!(s.step(), ServiceStep::Failed(FailedStep::LogReset));
        // The version request plus the log resets.
        assert_eq!(s.counters().sent, 1 + u64::from(SERVICE_TRIES));
        assert!(s.idle());
    }

    #[test]
    fn a_reply_advances_and_a_cached_crc_skips_the_items() {
        let cache = Arc::new(TocCache::new(None));
        let toc = CachedToc::new(
            TocPort::Log,
            0xabcd,
            vec![
                TocEntry {
                    index: 0,
                    type_byte: 7,
                    group: "pm".into(),
                    name: "vbat".into(),
                },
                TocEntry {
                    index: 1,
                    type_byte: 2,
                    group: "supervisor".into(),
                    name: "info".into(),
                },
            ],
        );
        cache.store(&toc).unwrap();
        let mut s = LinkServices::new("cf", Vec::new(), cache);
        let t = Instant::from_millis(1);
        answered(&mut s, t);
        s.poll(t).unwrap();
        s.on_downlink(&reset_reply());
        assert_eq!(s.step(), ServiceStep::LogInfo);
        let info = s.poll(t).unwrap();
        assert_eq!(info.data(), &[0x03]);
        s.on_downlink(&Downlink::Toc(
            TocPort::Log,
            TocReply::Info(TocInfo {
                count: 2,
                crc32: 0xabcd,
                log_limits: None,
            }),
        ));
        assert_eq!(s.step(), ServiceStep::CreateBlock);
        let create = s.poll(t).unwrap();
        let mut buf = [0u8; 32];
        let n = LogControl::parse(create.data())
            .unwrap()
            .emit(&mut buf)
            .unwrap();
        assert_eq!(&buf[..n], &[0x06, 0x42, 0x77, 0, 0, 0x22, 1, 0]);
        assert_eq!(s.counters().toc_item_requests, 0);
        assert_eq!(s.counters().cache_hits, 1);
    }

    #[test]
    fn firmware_logging_blocks_still_start_when_the_telemetry_block_cannot_be_made() {
        // A log TOC (cached) with stateEstimate.z but no pm.vbat: the telemetry block cannot be
        // built; the `height` block still is, and is reported.
        let cache = Arc::new(TocCache::new(None));
        let e = |index, type_byte, group: &str, name: &str| TocEntry {
            index,
            type_byte,
            group: group.into(),
            name: name.into(),
        };
        let toc = CachedToc::new(
            TocPort::Log,
            0x5151,
            vec![e(0, 1, "pm", "state"), e(1, 7, "stateEstimate", "z")],
        );
        cache.store(&toc).unwrap();
        let spec = height();
        let mut s =
            LinkServices::new("cf", Vec::new(), cache).with_blocks(CustomBlocks::new(vec![spec]));
        let t = Instant::from_millis(1);
        to_log_info(&mut s, t, 2, 0x5151);
        assert_eq!(s.step(), ServiceStep::CreateBlock);
        assert!(s.poll(t).is_none(), "the telemetry block cannot be built");
        assert_eq!(s.step(), ServiceStep::CreateLog(0));
        let create = s.poll(t).unwrap();
        assert_eq!(create.data(), &[0x06, 0x50, 0x77, 1, 0]);
        s.on_downlink(&Downlink::LogControl(LogControlReply {
            command: LogCommand::CreateV2,
            block_id: 0x50,
            status: FwStatus::Ok,
        }));
        assert_eq!(s.poll(t).unwrap().data(), &[0x03, 0x50, 2]);
        s.on_downlink(&Downlink::LogControl(LogControlReply {
            command: LogCommand::Start,
            block_id: 0x50,
            status: FwStatus::Ok,
        }));
        assert_eq!(s.step(), ServiceStep::Done);
        let changes: Vec<_> = s.take_block_changes().collect();
        assert_eq!(changes, [(0, BlockState::Started)]);
    }

    #[test]
    fn services_that_give_up_before_the_toc_report_every_block_refused() {
        let spec = height();
        let mut s = LinkServices::new("cf", Vec::new(), Arc::new(TocCache::new(None)))
            .with_blocks(CustomBlocks::new(vec![spec]));
        let t0 = Instant::from_millis(10);
        for k in 0..=SERVICE_TRIES {
            let _ = s.poll(t0 + SERVICE_RETRY * k);
        }
        assert_eq!(s.step(), ServiceStep::Failed(FailedStep::Version));
        let changes: Vec<_> = s.take_block_changes().collect();
        assert_eq!(
            changes,
            [(0, BlockState::Refused(BlockRefusal::ServicesFailed))]
        );
    }

    #[test]
    fn toc_items_are_fetched_in_a_window_and_matched_by_index() {
        let mut s = LinkServices::new("cf", Vec::new(), Arc::new(TocCache::new(None)));
        let t = Instant::from_millis(1);
        to_log_info(&mut s, t, 6, 7);
        assert_eq!(s.step(), ServiceStep::LogItems);
        let idx = |p: CrtpPacket| match TocRequest::parse(p.data()).unwrap() {
            TocRequest::Item { index } => index,
            TocRequest::Info => panic!("info"),
        };
        let first: Vec<u16> = (0..6).filter_map(|_| s.poll(t)).map(idx).collect();
        assert_eq!(first, [0, 1, 2, 3], "window of {TOC_WINDOW}");
        let item = |index: u16, g: &[u8], n: &[u8], ty: u8| {
            Downlink::Toc(
                TocPort::Log,
                TocReply::Item(radio::crtp::toc::TocItem {
                    index,
                    type_byte: ty,
                    names: NamePair::new(g, n).unwrap(),
                }),
            )
        };
        s.on_downlink(&item(2, b"g", b"c", 1));
        s.on_downlink(&item(2, b"g", b"c", 1)); // a duplicate is ignored
        assert_eq!(s.poll(t).map(idx), Some(4));
        assert_eq!(s.poll(t), None);
        // Index 0's reply is lost: it is asked again after the retry time.
        for (i, n) in [(1, b"b"), (3, b"d"), (4, b"e")] {
            s.on_downlink(&item(i, b"g", n, 1));
        }
        assert_eq!(s.poll(t).map(idx), Some(5));
        assert_eq!(s.poll(t + SERVICE_RETRY).map(idx), Some(0));
        s.on_downlink(&item(5, b"pm", b"vbat", 7));
        s.on_downlink(&item(0, b"supervisor", b"info", 2));
        assert_eq!(s.step(), ServiceStep::CreateBlock);
        let toc = s.log_toc().unwrap();
        let names: Vec<&str> = toc.items.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["info", "b", "c", "d", "e", "vbat"]);
        assert_eq!(s.counters().toc_item_requests, 6);
        assert_eq!(s.counters().retries, 1);
    }

    #[test]
    fn param_values_follow_the_toc_type() {
        assert_eq!(
            param_value(ParamValueType::U8, 2.0),
            Some(ParamValue::U8(2))
        );
        assert_eq!(param_value(ParamValueType::U8, 256.0), None);
        assert_eq!(
            param_value(ParamValueType::I16, -3.4),
            Some(ParamValue::I16(-3))
        );
        assert_eq!(
            param_value(ParamValueType::F32, 0.5),
            Some(ParamValue::F32(0.5))
        );
    }
}
