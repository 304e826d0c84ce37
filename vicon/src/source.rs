//! The [`MocapSource`] seam (a small sync trait every mocap input implements) and [`RxStats`], the
//! counters every source keeps, one per rejection reason (each protocol's `count_*` sits next to
//! its error enum: [`RxStats::count_udp`] in `udp::wire`, [`RxStats::count_ds`] in `ds::wire`).
//! The crate [`Error`] is defined at the crate root. Sources: [`crate::udp::source::UdpObjectSource`],
//! [`crate::ds::client::DataStreamSource`], [`crate::capture::ReplaySource`].

use crate::body::MocapFrame;
use flocktime::Duration;

// The crate error lives at the crate root (it wraps every codec's error); re-exported here at the
// path it had before.
pub use crate::{Error, ErrorKind};

/// A mocap input. One thread owns it and calls [`MocapSource::recv_timeout`] in a loop.
pub trait MocapSource {
    /// Wait at most about `timeout` for the next decoded frame. `Ok(None)`: nothing valid arrived
    /// (rejected input is counted in [`MocapSource::stats`], never returned as an error).
    /// The frame is a buffer the source reuses; copy what you keep.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<&MocapFrame>, Error>;

    /// The counters so far.
    fn stats(&self) -> RxStats;
}

/// Receive counters of a source; every rejection reason has its own counter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Datagrams (UDP) or packets (DataStream, replay records) received.
    pub received: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Frames decoded and handed on.
    pub frames: u64,
    /// UDP: datagrams from an address other than the configured sender.
    pub bad_sender: u64,
    /// Datagram/packet larger than the protocol allows.
    pub oversize: u64,
    /// UDP: shorter than the header.
    pub truncated: u64,
    /// UDP: item count does not fit the length.
    pub item_count: u64,
    /// UDP: unknown item id.
    pub item_id: u64,
    /// UDP: object data size ≠ 72.
    pub item_size: u64,
    /// Name not terminated, empty, too long or not printable ASCII.
    pub bad_name: u64,
    /// NaN or infinite value.
    pub non_finite: u64,
    /// More bodies than a frame holds.
    pub too_many_bodies: u64,
    /// DataStream: packet tag is not "Objects".
    pub bad_tag: u64,
    /// DataStream: an item or field runs past its enclosing length, or a count is implausible.
    pub malformed: u64,
    /// DataStream: rotation matrix not orthonormal.
    pub bad_rotation: u64,
    /// DataStream: protocol sequence broken (e.g. first packet lacks ObjectEnums).
    pub sequence: u64,
    /// DataStream: server refused because it declared Y-up.
    pub y_up: u64,
    /// DataStream: successful connects (handshake done).
    pub connects: u64,
    /// DataStream: connection attempts that failed, and connections lost.
    pub disconnects: u64,
    /// DataStream: times ServerPush produced nothing and ClientPull took over.
    pub pull_fallbacks: u64,
    /// Socket/file errors other than timeouts.
    pub io_errors: u64,
    /// UDP: bad items skipped (by their size field) inside datagrams whose other bodies were
    /// kept.
    pub items_skipped: u64,
    /// UDP: datagrams kept in part (some items skipped).
    pub partial: u64,
    /// UDP: stream integrity (second senders, frame numbers that do not fit, body conflicts).
    pub integrity: crate::integrity::Integrity,
    /// UDP: assembly of frames split over several datagrams.
    pub assembly: crate::integrity::AssemblyStats,
}

impl RxStats {
    /// Total of all rejection counters.
    pub fn rejected(&self) -> u64 {
        self.bad_sender
            + self.oversize
            + self.truncated
            + self.item_count
            + self.item_id
            + self.item_size
            + self.bad_name
            + self.non_finite
            + self.too_many_bodies
            + self.bad_tag
            + self.malformed
            + self.bad_rotation
            + self.sequence
            + self.y_up
    }
}
