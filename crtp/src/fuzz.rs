//! Fuzz bodies: plain functions that run every parser of `radio::crtp` on arbitrary bytes
//! and must never panic. A stable test drives them with a seeded RNG and the golden
//! fixtures; `cargo +nightly fuzz` can call them where nightly exists.

use super::commander::RpytSetpoint;
use super::console::ConsoleText;
use super::dispatch::{Downlink, Uplink};
use super::generic::{GenericSetpoint, NotifySetpointStop};
use super::hl::{HlCommand, HlReply};
use super::link::{Echo, LinkControl, LinkSourceReply, LinkSourceRequest};
use super::localization::{ExtPosition, ExtPositionPacked, LocGeneric};
use super::log::{LogControl, LogControlReply, LogData, LogType};
use super::param::{
    ParamReadReply, ParamReadRequest, ParamSetByName, ParamSetByNameReply, ParamValueType,
    ParamValueUpdated, ParamWrite,
};
use super::platform::{PlatformCommand, PlatformReply, VersionReply, VersionRequest};
use super::quat::CompressedQuat;
use super::supervisor::{
    SupervisorCommand, SupervisorCommandReply, SupervisorInfoReply, SupervisorInfoRequest,
};
use super::toc::{TocReply, TocRequest};
use super::{CrtpPacket, Payload, MAX_PAYLOAD};

/// Parse `bytes` with `P`; if it parses, re-emit it (must not panic either).
fn one<P: Payload>(bytes: &[u8]) -> usize {
    let mut buf = [0u8; 64];
    match P::parse(bytes) {
        Ok(v) => {
            let n = v.buffer_len();
            let _ = v.emit(&mut buf);
            let _ = v.emit(&mut [0u8; 2]);
            n
        }
        Err(_) => 0,
    }
}

/// Run every payload parser on `payload`. Returns how many accepted it (for test stats).
pub fn parse_payload(payload: &[u8]) -> usize {
    let results = [
        one::<RpytSetpoint>(payload),
        one::<GenericSetpoint>(payload),
        one::<NotifySetpointStop>(payload),
        one::<HlCommand>(payload),
        one::<HlReply>(payload),
        one::<ExtPosition>(payload),
        one::<LocGeneric>(payload),
        one::<ExtPositionPacked>(payload),
        one::<SupervisorCommand>(payload),
        one::<SupervisorCommandReply>(payload),
        one::<SupervisorInfoRequest>(payload),
        one::<SupervisorInfoReply>(payload),
        one::<PlatformCommand>(payload),
        one::<PlatformReply>(payload),
        one::<VersionRequest>(payload),
        one::<VersionReply>(payload),
        one::<Echo>(payload),
        one::<LinkSourceRequest>(payload),
        one::<LinkSourceReply>(payload),
        one::<LinkControl>(payload),
        one::<TocRequest>(payload),
        one::<TocReply>(payload),
        one::<ParamReadRequest>(payload),
        one::<ParamReadReply>(payload),
        one::<ParamWrite>(payload),
        one::<ParamSetByName>(payload),
        one::<ParamSetByNameReply>(payload),
        one::<ParamValueUpdated>(payload),
        one::<LogControl>(payload),
        one::<LogControlReply>(payload),
        one::<LogData>(payload),
        one::<ConsoleText>(payload),
    ];
    let accepted = results.iter().filter(|&&n| n > 0).count();
    if let Ok(d) = LogData::parse(payload) {
        let lists: [&[LogType]; 3] = [
            &[LogType::F32, LogType::F32, LogType::U16],
            &[
                LogType::U8,
                LogType::Fp16,
                LogType::I32,
                LogType::Unknown(0),
            ],
            &[LogType::I16; 16],
        ];
        for types in lists {
            let _ = d.matches_layout(types);
            for v in d.values(types).flatten() {
                let _ = v.as_f64();
            }
        }
    }
    if let Ok(w) = ParamWrite::parse(payload) {
        for code in 0..=15u8 {
            let _ = w.value.decode(ParamValueType::from(code));
        }
    }
    accepted
}

/// Run the frame parser, both dispatchers, every payload parser on the bytes after the
/// header and on the raw bytes, and the quaternion codec on the first 4 bytes. Never panics.
pub fn parse_any(bytes: &[u8]) -> usize {
    let mut n = 0;
    if let Ok(p) = CrtpPacket::parse(bytes) {
        let _ = p.header().is_null();
        let mut buf = [0u8; MAX_PAYLOAD + 1];
        let _ = p.emit(&mut buf);
        n += usize::from(Uplink::decode(&p).is_ok()) + usize::from(Downlink::decode(&p).is_ok());
        n += parse_payload(p.data());
    }
    n += parse_payload(bytes);
    if let Some(q) = bytes.get(..4).and_then(|b| <[u8; 4]>::try_from(b).ok()) {
        let d = CompressedQuat(u32::from_le_bytes(q)).decompress();
        let _ = CompressedQuat::compress(d);
    }
    n
}
