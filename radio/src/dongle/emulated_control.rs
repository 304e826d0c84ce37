//! The parts of an emulated Crazyradio that outlive its hand-over to a driver: the shared
//! [`EmulatedControl`] handle (unplug, per-peer links, late replies, OUT log) and the
//! [`TransferLog`] counters. The firmware behaviour itself is in `emulated`.

use super::emulated_air::LinkModel;

/// Transfer counters of the emulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TransferLog {
    /// Control transfers (accepted or stalled).
    pub control: u64,
    /// Bulk OUT transfers.
    pub bulk_out: u64,
    /// Bulk IN transfers that returned data.
    pub bulk_in: u64,
    /// Radio packets put on the air (first attempts; retries not counted).
    pub radio_packets: u64,
    /// Radio attempts including retries and repeated no-ack copies.
    pub radio_attempts: u64,
    /// Transactions reported acked.
    pub acked: u64,
    /// Replies that arrived after the host's IN timeout (late-reply faults injected).
    pub late_replies: u64,
    /// Bulk OUTs of exactly 64 bytes held back by a 5.4 (merged into the next command).
    pub held_outs: u64,
    /// Simulated time spent in transfers, µs.
    pub busy_us: u64,
}

/// What a test or a simulated world changes on a dongle it no longer owns (the dongle belongs to
/// a radio thread): unplug, per-peer link models, late replies, and a log of every bulk OUT.
#[derive(Debug, Default)]
pub(super) struct AirState {
    pub(super) unplugged: bool,
    pub(super) links: Vec<Option<LinkModel>>,
    pub(super) out_log: Option<Vec<(flocktime::Instant, Vec<u8>)>>,
    pub(super) late_reply_prob: f64,
    pub(super) late_next: u32,
}

/// A shareable handle on an emulated dongle's faults and OUT log ([`EmulatedCrazyradio::control`]).
#[derive(Debug, Clone, Default)]
pub struct EmulatedControl(std::sync::Arc<std::sync::Mutex<AirState>>);

impl EmulatedControl {
    pub(super) fn with<R>(&self, f: impl FnOnce(&mut AirState) -> R) -> R {
        let mut g = self
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f(&mut g)
    }

    /// Unplug (every later transfer fails with `Disconnected`) or plug back.
    pub fn set_plugged(&self, plugged: bool) {
        self.with(|s| s.unplugged = !plugged);
    }

    /// Change peer `peer`'s link model.
    pub fn set_link(&self, peer: usize, link: LinkModel) {
        self.with(|s| {
            if s.links.len() <= peer {
                s.links.resize(peer + 1, None);
            }
            if let Some(l) = s.links.get_mut(peer) {
                *l = Some(link);
            }
        });
    }

    /// Make each reply the host waits for (acked legacy packets, every inline packet) arrive
    /// after the host's IN timeout with probability `p` (0-1, seeded): that read times out and
    /// the reply then waits in the IN endpoint, where the next read finds it (protocol notes §0.6).
    pub fn set_late_reply_prob(&self, p: f64) {
        self.with(|s| s.late_reply_prob = p.clamp(0.0, 1.0));
    }

    /// Make the next reply the host waits for arrive late (on demand; adds up when repeated).
    pub fn late_reply_next(&self) {
        self.with(|s| s.late_next = s.late_next.saturating_add(1));
    }

    /// Start keeping every bulk OUT transfer with its (simulated) time.
    pub fn record_out(&self) {
        self.with(|s| s.out_log = Some(Vec::new()));
    }

    /// The bulk OUT transfers recorded so far (taken).
    pub fn take_out_log(&self) -> Vec<(flocktime::Instant, Vec<u8>)> {
        self.with(|s| s.out_log.as_mut().map(std::mem::take).unwrap_or_default())
    }
}
