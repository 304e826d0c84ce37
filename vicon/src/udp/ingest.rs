//! The receive pipeline of the Tracker UDP stream after the socket (pure, no clock, no I/O):
//! decode what can be kept of each datagram ([`super::wire::decode_lenient`]), judge it against
//! the established stream ([`crate::integrity::StreamGuard`]) and merge the parts of a frame
//! ([`super::assemble::FrameAssembler`]). The live receiver, capture replay and the simulator
//! all run this one pipeline, so a replayed capture yields the frames the live run saw.

use super::assemble::FrameAssembler;
use super::wire::{decode_lenient, MAX_DATAGRAM_LEN};
use crate::body::{BodyName, MocapFrame};
use crate::integrity::{GuardConfig, Judgement, StreamGuard};
use crate::source::RxStats;
use flocktime::Instant;
use std::net::SocketAddr;

/// Decoder, stream guard and frame assembler of one UDP stream.
#[derive(Debug, Clone)]
pub struct UdpIngest {
    part: MocapFrame,
    frame: MocapFrame,
    guard: StreamGuard,
    asm: FrameAssembler,
}

impl UdpIngest {
    /// A pipeline judging with `guard`; a frame is complete once all of `expected` are in
    /// (none: the bodies of the previous frame).
    pub fn new(guard: GuardConfig, expected: &[BodyName]) -> Self {
        UdpIngest {
            part: MocapFrame::default(),
            frame: MocapFrame::default(),
            guard: StreamGuard::new(guard),
            asm: FrameAssembler::new(expected),
        }
    }

    /// Digest one datagram `data` from `from` received at `rx_time` (the sender allowlist has
    /// already passed it). Every outcome is counted in `stats`; `false` when nothing of it was
    /// used (rejected or dropped).
    pub fn push(
        &mut self,
        from: SocketAddr,
        rx_time: Instant,
        data: &[u8],
        stats: &mut RxStats,
    ) -> bool {
        if data.len() > MAX_DATAGRAM_LEN {
            stats.oversize += 1;
            return false;
        }
        match decode_lenient(data, rx_time, &mut self.part) {
            Ok(d) if d.skipped > 0 => {
                stats.partial += 1;
                stats.items_skipped += d.skipped as u64;
            }
            Ok(_) => {}
            Err(e) => {
                stats.count_udp(e);
                return false;
            }
        }
        let frame_no = self.part.frame_no;
        let before = self.asm.stats().body_conflicts;
        let used = match self.guard.judge(rx_time, from, frame_no) {
            Judgement::NewFrame { restart } => {
                if restart {
                    tracing::warn!(%from, frame_no, "mocap stream re-established after the old one stopped");
                }
                self.asm.start(&self.part);
                true
            }
            Judgement::SameFrame => {
                self.asm.merge(&self.part);
                true
            }
            Judgement::Drop => false,
        };
        for _ in before..self.asm.stats().body_conflicts {
            self.guard.count_body_conflict(rx_time, from, frame_no);
        }
        stats.integrity = self.guard.integrity();
        stats.assembly = self.asm.stats();
        used
    }

    /// When an open, incomplete frame will be handed on (wake up then), if one is waiting.
    pub fn deadline(&self) -> Option<Instant> {
        self.asm.deadline()
    }

    /// The next frame to hand on, carrying the stream's integrity counters: a complete one, or
    /// with `now` (the time a receive found nothing pending) also one whose parts stopped
    /// coming (see [`FrameAssembler::pop`]).
    pub fn pop(&mut self, now: Option<Instant>, stats: &mut RxStats) -> Option<&MocapFrame> {
        let f = self.asm.pop(now)?;
        self.frame = *f;
        stats.frames += 1;
        stats.integrity = self.guard.integrity();
        stats.assembly = self.asm.stats();
        self.frame.integrity = stats.integrity;
        Some(&self.frame)
    }
}
