//! The emulated Crazyflie's parameter and log tables of contents (TOC v2, protocol notes §5.1):
//! the variable lists in link order, their type bytes, the chained CRC32 cache key, and the
//! info/item replies. Values live in `params.rs` and `logging.rs`.

use crate::profile::FirmwareProfile;
use radio::crtp::log::LogType;
use radio::crtp::param::ParamValueType;
use radio::crtp::text::NamePair;
use radio::crtp::toc::{LogLimits, TocInfo, TocItem, TocReply};

/// Most log blocks at once (`LOG_MAX_BLOCKS`).
pub const LOG_MAX_BLOCKS: u8 = 16;
/// Most log variables over all blocks (`LOG_MAX_OPS`).
pub const LOG_MAX_OPS: u8 = 128;

/// Param type-byte flag: read-only (bit 6).
pub const PARAM_READ_ONLY: u8 = 0x40;

/// What a log variable reads from the emulated Crazyflie.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogSource {
    /// `crtp.rxRate`: uplink CRTP packets in the last full second.
    CrtpRxRate,
    /// `crtp.txRate`: downlink CRTP packets in the last full second.
    CrtpTxRate,
    /// `pm.vbat`, V.
    Vbat,
    /// `pm.vbatMV`, mV.
    VbatMv,
    /// `pm.state` (0 battery, 3 low power).
    PmState,
    /// `pm.batteryLevel`, percent.
    BatteryLevel,
    /// `radio.rssi`: magnitude of the last RSSI, dB (40 means −40 dBm).
    RadioRssi,
    /// `radio.isConnected`: an uplink packet arrived in the last second.
    RadioConnected,
    /// `stabilizer.thrust`: the motor thrust command, PWM.
    Thrust,
    /// `stateEstimate.x`, m.
    X,
    /// `stateEstimate.y`, m.
    Y,
    /// `stateEstimate.z`, m.
    Z,
    /// `stateEstimate.vx`, m/s.
    Vx,
    /// `stateEstimate.vy`, m/s.
    Vy,
    /// `stateEstimate.vz`, m/s.
    Vz,
    /// `stateEstimate.roll`, deg (plant convention, see `plant.rs`).
    Roll,
    /// `stateEstimate.pitch`, deg (plant convention).
    Pitch,
    /// `stateEstimate.yaw`, deg, counter-clockwise positive.
    Yaw,
    /// `sys.canfly`: 1 when the supervisor allows flight (bit 3 of the bitfield).
    SysCanFly,
    /// `sys.isFlying`: 1 while flying (bit 4).
    SysIsFlying,
    /// `sys.isTumbled`: 1 when tumbled (bit 5; never, see `supervisor.rs`).
    SysIsTumbled,
    /// `supervisor.info`: the supervisor state bitfield.
    SupervisorInfo,
}

/// One log TOC variable.
#[derive(Debug, Clone, Copy)]
pub struct LogDef {
    /// Group name.
    pub group: &'static str,
    /// Variable name.
    pub name: &'static str,
    /// Storage type.
    pub ty: LogType,
    /// Where its value comes from.
    pub source: LogSource,
}

const fn lv(group: &'static str, name: &'static str, ty: LogType, source: LogSource) -> LogDef {
    LogDef {
        group,
        name,
        ty,
        source,
    }
}

/// The log TOC in link order (groups contiguous) of 2023.06 and later; `supervisor.info` is
/// last because 2023.02 has all but it ([`log_toc`]).
pub const LOG_TOC: &[LogDef] = &[
    lv("crtp", "rxRate", LogType::U16, LogSource::CrtpRxRate),
    lv("crtp", "txRate", LogType::U16, LogSource::CrtpTxRate),
    lv("pm", "vbat", LogType::F32, LogSource::Vbat),
    lv("pm", "vbatMV", LogType::U16, LogSource::VbatMv),
    lv("pm", "state", LogType::I8, LogSource::PmState),
    lv("pm", "batteryLevel", LogType::U8, LogSource::BatteryLevel),
    lv("radio", "rssi", LogType::U8, LogSource::RadioRssi),
    lv(
        "radio",
        "isConnected",
        LogType::U8,
        LogSource::RadioConnected,
    ),
    lv("stabilizer", "thrust", LogType::F32, LogSource::Thrust),
    lv("stateEstimate", "x", LogType::F32, LogSource::X),
    lv("stateEstimate", "y", LogType::F32, LogSource::Y),
    lv("stateEstimate", "z", LogType::F32, LogSource::Z),
    lv("stateEstimate", "vx", LogType::F32, LogSource::Vx),
    lv("stateEstimate", "vy", LogType::F32, LogSource::Vy),
    lv("stateEstimate", "vz", LogType::F32, LogSource::Vz),
    lv("stateEstimate", "roll", LogType::F32, LogSource::Roll),
    lv("stateEstimate", "pitch", LogType::F32, LogSource::Pitch),
    lv("stateEstimate", "yaw", LogType::F32, LogSource::Yaw),
    // @2023.02:src/modules/src/supervisor.c ~l.133-146 and @2023.06 ~l.389-408: group `sys`.
    lv("sys", "canfly", LogType::U8, LogSource::SysCanFly),
    lv("sys", "isFlying", LogType::U8, LogSource::SysIsFlying),
    lv("sys", "isTumbled", LogType::U8, LogSource::SysIsTumbled),
    // @2023.06:src/modules/src/supervisor.c ~l.434-445; not in 2023.02.
    lv(
        "supervisor",
        "info",
        LogType::U16,
        LogSource::SupervisorInfo,
    ),
];

/// The log TOC of `profile`: 2023.02 has no `supervisor.info` (its `supervisor.c` logs only
/// `sys.canfly`, `sys.isFlying`, `sys.isTumbled`).
pub fn log_toc(profile: FirmwareProfile) -> &'static [LogDef] {
    if profile.has_supervisor_info() {
        LOG_TOC
    } else {
        LOG_TOC.split_last().map_or(LOG_TOC, |(_, rest)| rest)
    }
}

/// What writing a parameter does besides storing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamEffect {
    /// Stored only.
    None,
    /// `stabilizer.stop` ≠ 0: emergency stop.
    EmergencyStop,
    /// `hlCommander.groupmask`: the HL group mask.
    GroupMask,
    /// `crtpsrv.echoDelay`: echo reply delay, ms.
    EchoDelay,
    /// `stabilizer.estimator`: 2 = Kalman (fuses external positions); anything else is the
    /// complementary filter, which ignores them.
    Estimator,
}

/// One parameter TOC variable.
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    /// Group name.
    pub group: &'static str,
    /// Variable name.
    pub name: &'static str,
    /// TOC type byte (value type in the low nibble, read-only in bit 6).
    pub type_byte: u8,
    /// Value at boot.
    pub default: f64,
    /// Side effect of a write.
    pub effect: ParamEffect,
}

impl ParamDef {
    /// The value type.
    pub fn value_type(&self) -> ParamValueType {
        ParamValueType::from(self.type_byte & 0x0F)
    }
    /// Read-only?
    pub fn read_only(&self) -> bool {
        self.type_byte & PARAM_READ_ONLY != 0
    }
}

const U8: u8 = 0x08;
const U16: u8 = 0x09;
const U32: u8 = 0x0A;
const F32: u8 = 0x06;

const fn pv(group: &'static str, name: &'static str, type_byte: u8, default: f64) -> ParamDef {
    ParamDef {
        group,
        name,
        type_byte,
        default,
        effect: ParamEffect::None,
    }
}

const fn pe(group: &'static str, name: &'static str, ty: u8, d: f64, e: ParamEffect) -> ParamDef {
    ParamDef {
        group,
        name,
        type_byte: ty,
        default: d,
        effect: e,
    }
}

/// Index of `hlCommander.groupmask` in [`PARAM_TOC`] (its boot value comes from the firmware
/// parameters).
pub const PARAM_GROUPMASK: usize = 7;

/// The parameter TOC in link order (groups contiguous).
pub const PARAM_TOC: &[ParamDef] = &[
    pv("commander", "enHighLevel", U8, 1.0),
    pv("cpu", "flash", U16 | PARAM_READ_ONLY, 1024.0),
    pe("crtpsrv", "echoDelay", U16, 0.0, ParamEffect::EchoDelay),
    pv("firmware", "revision0", U32 | PARAM_READ_ONLY, 0.0),
    pv("firmware", "modified", U8 | PARAM_READ_ONLY, 0.0),
    pv("flightmode", "stabModeYaw", U8, 0.0),
    pv("flightmode", "posSet", U8, 0.0),
    pe("hlCommander", "groupmask", U8, 1.0, ParamEffect::GroupMask),
    pv("locSrv", "extPosStdDev", F32, 0.01),
    pv("locSrv", "extQuatStdDev", F32, 4.5e-3),
    pv("pm", "lowVoltage", F32, 3.2),
    pv("pm", "criticalLowVoltage", F32, 3.0),
    // 0 = "any": without a positioning deck the firmware runs the complementary filter, which
    // ignores external positions (crazyflie-firmware src/modules/src/estimator.c
    // `estimatorInit`: `deckGetRequiredEstimator()`, else complementary). The unkind default:
    // the ground station must set 2 (Kalman) at connect.
    pe("stabilizer", "estimator", U8, 0.0, ParamEffect::Estimator),
    pv("stabilizer", "controller", U8, 1.0),
    pe("stabilizer", "stop", U8, 0.0, ParamEffect::EmergencyStop),
];

/// Standard reflected CRC-32 (polynomial 0xEDB88320), streaming.
#[derive(Debug, Clone, Copy)]
pub struct Crc32(u32);

impl Crc32 {
    /// A fresh CRC.
    pub fn new() -> Self {
        Crc32(0xFFFF_FFFF)
    }
    /// Feed bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u32::from(b);
            for _ in 0..8 {
                let mask = (self.0 & 1).wrapping_neg();
                self.0 = (self.0 >> 1) ^ (0xEDB8_8320 & mask);
            }
        }
    }
    /// The CRC of everything fed.
    pub fn finish(self) -> u32 {
        !self.0
    }
}

impl Default for Crc32 {
    fn default() -> Self {
        Crc32::new()
    }
}

/// CRC-32 of one buffer.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(bytes);
    c.finish()
}

/// Group-marker type bytes in the CRC chain: start (0x81) and stop (0x80).
const GROUP_START: u8 = 0x81;
const GROUP_STOP: u8 = 0x80;

fn chain(prev: u32, ty: u8, parts: &[&[u8]]) -> u32 {
    let mut c = Crc32::new();
    c.update(&prev.to_le_bytes());
    c.update(&[ty]);
    for p in parts {
        c.update(p);
    }
    c.finish()
}

/// The chained TOC CRC: each entry (group start, variables, group stop "stop_<group>") in link
/// order runs CRC32 over (previous CRC LE, type byte, name), starting from 0.
pub fn toc_crc<'a>(entries: impl Iterator<Item = (&'a str, &'a str, u8)>) -> u32 {
    let mut crc = 0u32;
    let mut open: Option<&str> = None;
    for (group, name, ty) in entries {
        if open != Some(group) {
            if let Some(g) = open {
                crc = chain(crc, GROUP_STOP, &[b"stop_", g.as_bytes()]);
            }
            crc = chain(crc, GROUP_START, &[group.as_bytes()]);
            open = Some(group);
        }
        crc = chain(crc, ty, &[name.as_bytes()]);
    }
    if let Some(g) = open {
        crc = chain(crc, GROUP_STOP, &[b"stop_", g.as_bytes()]);
    }
    crc
}

/// CRC of the log TOC `toc` ([`log_toc`]).
pub fn log_toc_crc(toc: &[LogDef]) -> u32 {
    toc_crc(toc.iter().map(|d| (d.group, d.name, u8::from(d.ty))))
}

/// CRC of [`PARAM_TOC`].
pub fn param_toc_crc() -> u32 {
    toc_crc(PARAM_TOC.iter().map(|d| (d.group, d.name, d.type_byte)))
}

/// The log TOC info reply for `toc`.
pub fn log_info(toc: &[LogDef], crc32: u32) -> TocReply {
    TocReply::Info(TocInfo {
        count: toc.len() as u16,
        crc32,
        log_limits: Some(LogLimits {
            max_blocks: LOG_MAX_BLOCKS,
            max_ops: LOG_MAX_OPS,
        }),
    })
}

/// The param TOC info reply.
pub fn param_info(crc32: u32) -> TocReply {
    TocReply::Info(TocInfo {
        count: PARAM_TOC.len() as u16,
        crc32,
        log_limits: None,
    })
}

fn item(index: u16, type_byte: u8, group: &str, name: &str) -> TocReply {
    match NamePair::new(group.as_bytes(), name.as_bytes()) {
        Ok(names) => TocReply::Item(TocItem {
            index,
            type_byte,
            names,
        }),
        Err(_) => TocReply::ItemOutOfRange,
    }
}

/// The log TOC item reply for `index` of `toc` (`[02]` alone when out of range).
pub fn log_item(toc: &[LogDef], index: u16) -> TocReply {
    match toc.get(usize::from(index)) {
        Some(d) => item(index, u8::from(d.ty), d.group, d.name),
        None => TocReply::ItemOutOfRange,
    }
}

/// The param TOC item reply for `index`.
pub fn param_item(index: u16) -> TocReply {
    match PARAM_TOC.get(usize::from(index)) {
        Some(d) => item(index, d.type_byte, d.group, d.name),
        None => TocReply::ItemOutOfRange,
    }
}

/// Find a parameter by group and name.
pub fn find_param(group: &[u8], name: &[u8]) -> Option<usize> {
    PARAM_TOC
        .iter()
        .position(|d| d.group.as_bytes() == group && d.name.as_bytes() == name)
}

/// Find a log variable by `"group.name"` (for tests and tools).
pub fn find_log(full: &str) -> Option<u16> {
    LOG_TOC
        .iter()
        .position(|d| full.split_once('.') == Some((d.group, d.name)))
        .map(|i| i as u16)
}

/// Find a parameter by `"group.name"` (for tests and tools).
pub fn find_param_full(full: &str) -> Option<u16> {
    let (g, n) = full.split_once('.')?;
    find_param(g.as_bytes(), n.as_bytes()).map(|i| i as u16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn tables_are_grouped_and_fit_an_item_reply() {
        for (g, n) in LOG_TOC
            .iter()
            .map(|d| (d.group, d.name))
            .chain(PARAM_TOC.iter().map(|d| (d.group, d.name)))
        {
            assert!(g.len() + n.len() + 2 <= 26, "{g}.{n}");
        }
        for t in [
            LOG_TOC.iter().map(|d| d.group).collect::<Vec<_>>(),
            PARAM_TOC.iter().map(|d| d.group).collect::<Vec<_>>(),
        ] {
            let mut seen: Vec<&str> = Vec::new();
            for w in t.windows(2) {
                if w[0] != w[1] {
                    assert!(!seen.contains(&w[1]), "group {} split", w[1]);
                    seen.push(w[0]);
                }
            }
        }
        assert_eq!(PARAM_TOC[PARAM_GROUPMASK].effect, ParamEffect::GroupMask);
    }

    #[test]
    fn crc_changes_with_the_variable_set() {
        let a = toc_crc([("g", "a", 7u8), ("g", "b", 7)].into_iter());
        let b = toc_crc([("g", "a", 7u8), ("g", "b", 2)].into_iter());
        let c = toc_crc([("g", "a", 7u8), ("h", "b", 7)].into_iter());
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(log_toc_crc(LOG_TOC), log_toc_crc(LOG_TOC));
        assert_ne!(log_toc_crc(LOG_TOC), param_toc_crc());
        let old = log_toc(FirmwareProfile::V2023_02);
        assert_eq!(old.len() + 1, LOG_TOC.len());
        assert!(!old.iter().any(|d| d.group == "supervisor"));
        assert_ne!(log_toc_crc(old), log_toc_crc(LOG_TOC));
    }
}
