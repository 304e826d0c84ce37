//! Log blocks of the emulated Crazyflie (protocol notes §5.3): create/append v2, start (10 ms
//! units and v2 ms), stop, delete, reset with the firmware's errnos and limits (16 blocks, 128
//! variables, 26 value bytes per block), and the periodic log data packets with the 24-bit
//! millisecond timestamp. Variable values are supplied by the caller per [`LogSource`].
//! Stray bytes after the last whole record of a create/append (cflib's 10-variable block) are
//! ignored, as the firmware reads only `(size − 2) / 3` records
//! (`bitcraze/crazyflie-firmware@2026.04:src/modules/src/log.c` ~l.339-347).

use super::toc::{LogDef, LogSource, LOG_MAX_BLOCKS, LOG_MAX_OPS, LOG_TOC};
use radio::crtp::log::{LogCommand, LogControl, LogControlReply, LogData, LogType, LogValue};
use radio::crtp::log::{LogVar, LogVarSource};
use radio::crtp::FwStatus;

/// Value bytes per block (`LOG_MAX_LEN`).
pub const LOG_MAX_LEN: usize = 26;

#[derive(Debug, Clone, Copy)]
struct BlockVar {
    source: LogSource,
    fetch_as: LogType,
}

const NO_VAR: BlockVar = BlockVar {
    source: LogSource::Vbat,
    fetch_as: LogType::U8,
};

#[derive(Debug, Clone, Copy)]
struct Block {
    id: u8,
    vars: [BlockVar; LOG_MAX_LEN],
    n_vars: u8,
    bytes: u8,
    /// Period, ms; 0 = one sample then stop.
    period_ms: u32,
    running: bool,
    next_due_ms: u64,
}

impl Block {
    fn vars(&self) -> &[BlockVar] {
        self.vars.get(..usize::from(self.n_vars)).unwrap_or(&[])
    }
}

/// The log block table.
#[derive(Debug, Clone)]
pub struct LogBlocks {
    blocks: [Option<Block>; LOG_MAX_BLOCKS as usize],
    ops_used: usize,
    /// The log TOC the variable ids index (`toc::log_toc` of the firmware's profile).
    toc: &'static [LogDef],
}

impl Default for LogBlocks {
    fn default() -> Self {
        Self::new(LOG_TOC)
    }
}

impl LogBlocks {
    /// An empty table over the log TOC `toc`.
    pub fn new(toc: &'static [LogDef]) -> Self {
        LogBlocks {
            blocks: [None; LOG_MAX_BLOCKS as usize],
            ops_used: 0,
            toc,
        }
    }
}

fn reply(command: LogCommand, block_id: u8, status: FwStatus) -> LogControlReply {
    LogControlReply {
        command,
        block_id,
        status,
    }
}

/// Half-float bits of `v` (round to nearest, overflow to infinity).
pub fn f32_to_fp16(v: f32) -> u16 {
    let b = v.to_bits();
    let sign = ((b >> 16) & 0x8000) as u16;
    let exp = ((b >> 23) & 0xFF) as i32;
    let mant = b & 0x7F_FFFF;
    if exp == 0xFF {
        return sign | 0x7C00 | if mant != 0 { 0x200 } else { 0 };
    }
    let e = exp - 127 + 15;
    if e >= 31 {
        return sign | 0x7C00;
    }
    if e <= 0 {
        if e < -10 {
            return sign;
        }
        let m = (mant | 0x80_0000) >> (1 - e);
        return sign | ((m + 0x1000) >> 13) as u16;
    }
    let h = (u32::from(sign) << 16) | ((e as u32) << 23) | mant;
    let rounded = (h & 0x7FFF_FFFF) + 0x1000;
    sign | ((rounded >> 13) as u16 & 0x7FFF)
}

/// `v` converted to a log value of type `ty` (saturating casts).
pub fn to_log_value(ty: LogType, v: f64) -> LogValue {
    match ty {
        LogType::U8 => LogValue::U8(v as u8),
        LogType::U16 => LogValue::U16(v as u16),
        LogType::U32 => LogValue::U32(v as u32),
        LogType::I8 => LogValue::I8(v as i8),
        LogType::I16 => LogValue::I16(v as i16),
        LogType::I32 => LogValue::I32(v as i32),
        LogType::Fp16 => LogValue::Fp16(f32_to_fp16(v as f32)),
        LogType::F32 | LogType::Unknown(_) => LogValue::F32(v as f32),
    }
}

impl LogBlocks {
    /// Number of blocks in use.
    pub fn len(&self) -> usize {
        self.blocks.iter().flatten().count()
    }

    /// True when no block exists.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of running blocks.
    pub fn running(&self) -> usize {
        self.blocks.iter().flatten().filter(|b| b.running).count()
    }

    fn slot(&mut self, id: u8) -> Option<&mut Block> {
        self.blocks.iter_mut().flatten().find(|b| b.id == id)
    }

    fn delete(&mut self, id: u8) -> bool {
        for s in &mut self.blocks {
            if let Some(b) = s {
                if b.id == id {
                    self.ops_used = self.ops_used.saturating_sub(usize::from(b.n_vars));
                    *s = None;
                    return true;
                }
            }
        }
        false
    }

    /// Check and append `vars` to block `id` atomically.
    fn append(&mut self, id: u8, vars: &[LogVar]) -> FwStatus {
        let ops_used = self.ops_used;
        let toc = self.toc;
        let Some(b) = self.slot(id) else {
            return FwStatus::NoEntry;
        };
        let mut bytes = usize::from(b.bytes);
        let mut n = usize::from(b.n_vars);
        let mut next = b.vars;
        for v in vars {
            let LogVarSource::Toc { id: var_id } = v.source else {
                return FwStatus::NoEntry; // raw memory variables are not emulated
            };
            let Some(def) = toc.get(usize::from(var_id)) else {
                return FwStatus::NoEntry;
            };
            let Some(size) = v.fetch_as.size() else {
                return FwStatus::NoEntry;
            };
            bytes += size;
            if bytes > LOG_MAX_LEN {
                return FwStatus::TooBig;
            }
            let Some(slot) = next.get_mut(n) else {
                return FwStatus::TooBig;
            };
            *slot = BlockVar {
                source: def.source,
                fetch_as: v.fetch_as,
            };
            n += 1;
        }
        if ops_used + vars.len() > usize::from(LOG_MAX_OPS) {
            return FwStatus::NoMemory;
        }
        b.vars = next;
        b.n_vars = n as u8;
        b.bytes = bytes as u8;
        self.ops_used += vars.len();
        FwStatus::Ok
    }

    /// Handle one control command at `now_ms` (ms since boot) and return its reply.
    pub fn control(&mut self, c: &LogControl, now_ms: u64) -> LogControlReply {
        match *c {
            LogControl::CreateV2 { block_id, vars } => {
                if self.slot(block_id).is_some() {
                    return reply(LogCommand::CreateV2, block_id, FwStatus::Exists);
                }
                let Some(free) = self.blocks.iter_mut().find(|s| s.is_none()) else {
                    return reply(LogCommand::CreateV2, block_id, FwStatus::NoMemory);
                };
                *free = Some(Block {
                    id: block_id,
                    vars: [NO_VAR; LOG_MAX_LEN],
                    n_vars: 0,
                    bytes: 0,
                    period_ms: 0,
                    running: false,
                    next_due_ms: 0,
                });
                let st = self.append(block_id, vars.vars());
                if st != FwStatus::Ok {
                    self.delete(block_id);
                }
                reply(LogCommand::CreateV2, block_id, st)
            }
            LogControl::AppendV2 { block_id, vars } => {
                let st = self.append(block_id, vars.vars());
                reply(LogCommand::AppendV2, block_id, st)
            }
            LogControl::Delete { block_id } => {
                let st = if self.delete(block_id) {
                    FwStatus::Ok
                } else {
                    FwStatus::NoEntry
                };
                reply(LogCommand::Delete, block_id, st)
            }
            LogControl::Start {
                block_id,
                period_10ms,
            } => self.start(
                LogCommand::Start,
                block_id,
                u32::from(period_10ms) * 10,
                now_ms,
            ),
            LogControl::StartV2 {
                block_id,
                period_ms,
            } => self.start(LogCommand::StartV2, block_id, period_ms.into(), now_ms),
            LogControl::Stop { block_id } => {
                let st = match self.slot(block_id) {
                    Some(b) => {
                        b.running = false;
                        FwStatus::Ok
                    }
                    None => FwStatus::NoEntry,
                };
                reply(LogCommand::Stop, block_id, st)
            }
            LogControl::Reset => {
                self.blocks = [None; LOG_MAX_BLOCKS as usize];
                self.ops_used = 0;
                reply(LogCommand::Reset, 0, FwStatus::Ok)
            }
        }
    }

    fn start(&mut self, cmd: LogCommand, id: u8, period_ms: u32, now_ms: u64) -> LogControlReply {
        let st = match self.slot(id) {
            Some(b) => {
                b.period_ms = period_ms;
                b.running = true;
                b.next_due_ms = now_ms + u64::from(period_ms);
                FwStatus::Ok
            }
            None => FwStatus::NoEntry,
        };
        reply(cmd, id, st)
    }

    /// The earliest time (ms since boot) a running block is due, if any.
    pub fn next_due_ms(&self) -> Option<u64> {
        self.blocks
            .iter()
            .flatten()
            .filter(|b| b.running)
            .map(|b| b.next_due_ms)
            .min()
    }

    /// Emit every block due at `now_ms` through `out`, reading values with `value`.
    pub fn emit_due(
        &mut self,
        now_ms: u64,
        value: impl Fn(LogSource) -> f64,
        mut out: impl FnMut(LogData),
    ) {
        if self.next_due_ms().map_or(true, |t| t > now_ms) {
            return;
        }
        for b in self.blocks.iter_mut().flatten() {
            if !b.running || b.next_due_ms > now_ms {
                continue;
            }
            let mut vals = [LogValue::U8(0); LOG_MAX_LEN];
            for (slot, v) in vals.iter_mut().zip(b.vars()) {
                *slot = to_log_value(v.fetch_as, value(v.source));
            }
            let ts = (now_ms & u64::from(LogData::MAX_TIMESTAMP_MS)) as u32;
            let vals = vals.get(..usize::from(b.n_vars)).unwrap_or(&[]);
            if let Ok(d) = LogData::new(b.id, ts, vals) {
                out(d);
            }
            if b.period_ms == 0 {
                b.running = false;
            } else {
                b.next_due_ms += u64::from(b.period_ms);
                if b.next_due_ms <= now_ms {
                    b.next_due_ms = now_ms + u64::from(b.period_ms);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radio::crtp::log::fp16_to_f32;

    #[test]
    fn fp16_round_trips_common_values() {
        for v in [0.0f32, 1.0, -2.5, 0.5, 1000.0, 3.25, 65504.0, 1e-5] {
            let back = fp16_to_f32(f32_to_fp16(v));
            assert!((back - v).abs() <= v.abs() * 1e-3 + 1e-7, "{v} -> {back}");
        }
        assert!(fp16_to_f32(f32_to_fp16(1e6)).is_infinite());
    }
}
