//! The `firmware_logging` blocks of one link (`crate::config::fwlog`): built from the Crazyflie's
//! log TOC at connect (each variable looked up by name and fetched in its own TOC type; a block
//! whose names are missing or whose values exceed the firmware's 26 bytes is refused with the
//! reason, the others still run), their create/start packets, and the decoding of their log
//! data into [`FwLogSample`]s for the recorder. Block `k` has id [`CUSTOM_BLOCK_BASE`] + k. The
//! radio thread hands samples and refusals over a bounded channel ([`FwLogTx`]); a full channel
//! drops the sample and counts it, never waits.

use crossbeam::channel::{Receiver, Sender, TrySendError};
use flocktime::Instant;
use radio::crtp::log::{LogControl, LogData, LogType, LogVar, LogVarList};
use radio::crtp::{CrtpPacket, Message};

use super::toc_cache::CachedToc;
use crate::config::fwlog::LogBlockSpec;
pub use crate::record::fwlog::{refusal_text, BlockRefusal, FwLogMsg, FwLogSample, MAX_VALUES};

/// Block id of the first `firmware_logging` block.
pub const CUSTOM_BLOCK_BASE: u8 = 0x50;
/// Capacity of the radio → recorder channel.
pub const FWLOG_QUEUE_LEN: usize = 4096;

/// Where a block is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockState {
    /// Not yet set up on this connect.
    Waiting,
    /// Streaming.
    Started,
    /// Not running, and why.
    Refused(BlockRefusal),
}

/// The sending side, with its drop counter.
#[derive(Debug, Clone)]
pub struct FwLogTx {
    tx: Sender<FwLogMsg>,
    dropped: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl FwLogTx {
    /// Hand over `m`; counted as dropped when the recorder is behind or gone.
    pub fn send(&self, m: FwLogMsg) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = self.tx.try_send(m) {
            self.dropped
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// A channel for firmware-log messages; the counter counts what it dropped.
pub fn fwlog_channel(
    dropped: std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> (FwLogTx, Receiver<FwLogMsg>) {
    let (tx, rx) = crossbeam::channel::bounded(FWLOG_QUEUE_LEN);
    (FwLogTx { tx, dropped }, rx)
}

#[derive(Debug, Clone)]
struct Block {
    spec: LogBlockSpec,
    types: Vec<LogType>,
    state: BlockState,
}

/// The blocks of one link.
#[derive(Debug, Clone, Default)]
pub struct CustomBlocks {
    blocks: Vec<Block>,
}

impl CustomBlocks {
    /// Blocks for these topics (at most [`crate::config::fwlog::MAX_BLOCKS`], as validated).
    pub fn new(specs: Vec<LogBlockSpec>) -> Self {
        CustomBlocks {
            blocks: specs
                .into_iter()
                .map(|spec| Block {
                    types: Vec::with_capacity(spec.vars.len()),
                    spec,
                    state: BlockState::Waiting,
                })
                .collect(),
        }
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    /// True without blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// Block `k`'s topic and state.
    pub fn get(&self, k: usize) -> Option<(&LogBlockSpec, BlockState)> {
        self.blocks.get(k).map(|b| (&b.spec, b.state))
    }

    /// Every block back to waiting (a reconnect).
    pub fn restart(&mut self) {
        for b in &mut self.blocks {
            b.state = BlockState::Waiting;
            b.types.clear();
        }
    }

    /// Mark block `k`.
    pub fn set_state(&mut self, k: usize, s: BlockState) {
        if let Some(b) = self.blocks.get_mut(k) {
            b.state = s;
        }
    }

    /// Block `k`'s create packet from the log TOC; `Err` says why it cannot run.
    pub fn create_packet(&mut self, k: usize, toc: &CachedToc) -> Result<CrtpPacket, BlockRefusal> {
        let Some(b) = self.blocks.get_mut(k) else {
            return Err(BlockRefusal::NoReply);
        };
        let mut vars = [LogVar::toc(0, LogType::U8); crate::config::fwlog::MAX_VARS_PER_BLOCK];
        b.types.clear();
        let mut bytes = 0usize;
        for (i, name) in b.spec.vars.iter().enumerate() {
            let var = u8::try_from(i).unwrap_or(u8::MAX);
            let e = toc.find(name).ok_or(BlockRefusal::NotInToc { var })?;
            let ty = LogType::from(e.type_byte & 0x0F);
            bytes += ty.size().ok_or(BlockRefusal::NotInToc { var })?;
            if let Some(slot) = vars.get_mut(i) {
                *slot = LogVar::toc(e.index, ty);
            }
            b.types.push(ty);
        }
        if bytes > LogData::MAX_VALUES {
            return Err(BlockRefusal::TooLarge {
                bytes: u8::try_from(bytes).unwrap_or(u8::MAX),
            });
        }
        let list = vars
            .get(..b.spec.vars.len())
            .and_then(|v| LogVarList::new(v).ok())
            .ok_or(BlockRefusal::TooLarge {
                bytes: u8::try_from(bytes).unwrap_or(u8::MAX),
            })?;
        LogControl::CreateV2 {
            block_id: block_id(k),
            vars: list,
        }
        .to_packet()
        .map_err(|_| BlockRefusal::TooLarge {
            bytes: u8::try_from(bytes).unwrap_or(u8::MAX),
        })
    }

    /// Block `k`'s start packet.
    pub fn start_packet(&self, k: usize) -> Option<CrtpPacket> {
        let b = self.blocks.get(k)?;
        LogControl::Start {
            block_id: block_id(k),
            period_10ms: b.spec.period_10ms,
        }
        .to_packet()
        .ok()
    }

    /// Decode `ld` if it is one of these blocks and it runs.
    pub fn decode(&self, ld: &LogData, uav: u16, at: Instant) -> Option<FwLogSample> {
        let k = usize::from(ld.block_id.checked_sub(CUSTOM_BLOCK_BASE)?);
        let b = self.blocks.get(k)?;
        if b.state != BlockState::Started || !ld.matches_layout(&b.types) {
            return None;
        }
        let mut s = FwLogSample {
            uav,
            topic: u8::try_from(k).ok()?,
            at,
            fw_time_ms: ld.timestamp_ms,
            n: 0,
            values: [0.0; MAX_VALUES],
        };
        for (slot, v) in s.values.iter_mut().zip(ld.values(&b.types)) {
            *slot = v.ok()?.as_f64();
            s.n += 1;
        }
        Some(s)
    }
}

/// Block `k`'s id.
pub fn block_id(k: usize) -> u8 {
    CUSTOM_BLOCK_BASE.saturating_add(u8::try_from(k).unwrap_or(u8::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::toc_cache::TocEntry;
    use radio::crtp::log::LogValue;
    use radio::crtp::toc::TocPort;

    fn toc() -> CachedToc {
        let e = |index, type_byte, group: &str, name: &str| TocEntry {
            index,
            type_byte,
            group: group.into(),
            name: name.into(),
        };
        CachedToc::new(
            TocPort::Log,
            7,
            vec![
                e(0, 7, "pm", "vbat"),
                e(1, 7, "stateEstimate", "z"),
                e(2, 1, "radio", "rssi"),
            ],
        )
    }

    fn spec(vars: &[&str]) -> LogBlockSpec {
        LogBlockSpec {
            topic: "t".into(),
            rate_hz: 50.0,
            period_10ms: 2,
            vars: vars.iter().map(|v| (*v).to_owned()).collect(),
        }
    }

    #[test]
    fn a_block_is_created_from_the_toc_and_its_data_decoded() {
        let mut b = CustomBlocks::new(vec![spec(&["stateEstimate.z", "pm.vbat", "radio.rssi"])]);
        let p = b.create_packet(0, &toc()).expect("fits");
        // [CreateV2][id] then per var [type<<4|type][u16 id].
        assert_eq!(p.data(), &[6, 0x50, 0x77, 1, 0, 0x77, 0, 0, 0x11, 2, 0]);
        assert_eq!(
            b.start_packet(0).map(|p| p.data().to_vec()),
            Some(vec![3, 0x50, 2])
        );
        let ld = LogData::new(
            0x50,
            1234,
            &[LogValue::F32(0.5), LogValue::F32(3.9), LogValue::U8(200)],
        )
        .expect("ld");
        assert!(
            b.decode(&ld, 2, Instant::from_millis(1)).is_none(),
            "not started yet"
        );
        b.set_state(0, BlockState::Started);
        let s = b.decode(&ld, 2, Instant::from_millis(1)).expect("sample");
        assert_eq!((s.uav, s.topic, s.fw_time_ms), (2, 0, 1234));
        assert_eq!(s.values().len(), 3);
        assert!((s.values()[1] - 3.9).abs() < 1e-6);
        let other = LogData::new(0x42, 1, &[LogValue::F32(0.5)]).expect("ld");
        assert!(b.decode(&other, 2, Instant::from_millis(1)).is_none());
    }

    #[test]
    fn missing_names_and_oversized_blocks_are_refused_in_words() {
        let mut b = CustomBlocks::new(vec![spec(&["pm.vbat", "pm.nothere"])]);
        let why = b.create_packet(0, &toc()).expect_err("missing");
        assert_eq!(why, BlockRefusal::NotInToc { var: 1 });
        let text = refusal_text("cf1", &spec(&["pm.vbat", "pm.nothere"]), why);
        assert!(
            text.contains("`pm.nothere` is not in this Crazyflie's log TOC"),
            "{text}"
        );
        let big: Vec<String> = (0..7).map(|_| "pm.vbat".to_owned()).collect();
        let mut b = CustomBlocks::new(vec![LogBlockSpec {
            vars: big,
            ..spec(&[])
        }]);
        assert_eq!(
            b.create_packet(0, &toc()).err(),
            Some(BlockRefusal::TooLarge { bytes: 28 })
        );
    }
}
