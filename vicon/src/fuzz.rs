//! Fuzz bodies: plain functions that push arbitrary bytes through each decoder exactly as the live
//! sources do. Stable tests run corpora and random inputs through them; a cargo-fuzz target would
//! call the same functions. None of them may panic.

use crate::body::MocapFrame;
use crate::capture::ReplaySource;
use crate::ds::state::DsState;
use crate::ds::wire::{split_packet, Split, PACKET_HEADER_LEN};
use crate::source::{MocapSource, RxStats};
use crate::udp::wire::{ObjectStream, MAX_DATAGRAM_LEN};
use flocktime::{Duration, Instant};

/// One UDP datagram through the receiver's checks; the outcome is counted in `stats`.
pub fn udp(data: &[u8], frame: &mut MocapFrame, stats: &mut RxStats) -> bool {
    stats.received += 1;
    if data.len() > MAX_DATAGRAM_LEN {
        stats.oversize += 1;
        return false;
    }
    match ObjectStream::parse(data).and_then(|s| s.to_frame(Instant::ZERO, frame)) {
        Ok(()) => {
            stats.frames += 1;
            true
        }
        Err(e) => {
            stats.count_udp(e);
            false
        }
    }
}

/// A DataStream byte stream (as read from TCP, delivered in chunks of `chunk` bytes) through
/// framing and session state. A framing error ends the "connection" like the live client does;
/// returns the frames decoded.
pub fn datastream(stream: &[u8], chunk: usize, stats: &mut RxStats) -> u64 {
    let mut state = DsState::new();
    let mut frame = MocapFrame::default();
    let mut buf: Vec<u8> = Vec::new();
    let mut frames = 0;
    for piece in stream.chunks(chunk.max(1)) {
        buf.extend_from_slice(piece);
        loop {
            match split_packet(&buf) {
                Ok(Split::Incomplete { .. }) => break,
                Ok(Split::Packet { consumed, .. }) => {
                    stats.received += 1;
                    let body = buf.get(PACKET_HEADER_LEN..consumed).unwrap_or(&[]);
                    match state.on_packet(body, Instant::ZERO, &mut frame, stats) {
                        Ok(crate::ds::state::PacketKind::Frame) => {
                            frames += 1;
                            stats.frames += 1;
                        }
                        Ok(_) => {}
                        Err(e) => stats.count_ds(e),
                    }
                    buf.drain(..consumed);
                }
                Err(e) => {
                    stats.count_ds(e);
                    return frames;
                }
            }
        }
    }
    frames
}

/// A capture file's bytes through [`ReplaySource`]; returns the frames replayed.
pub fn capture(data: &[u8]) -> u64 {
    let Ok(mut src) = ReplaySource::new(data.to_vec()) else {
        return 0;
    };
    let mut n = 0;
    while let Ok(Some(_)) = src.recv_timeout(Duration::ZERO) {
        n += 1;
    }
    n
}
