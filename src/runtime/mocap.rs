//! The mocap thread: owns a [`vicon::MocapSource`], blocks in `recv_timeout`, and writes each
//! decoded frame into its latest-value slot to the control thread (a stale pose is worse than a dropped one),
//! counting frames and ringing the control thread's doorbell (for the mocap-triggered loop).
//! A source that ends or fails for good leaves the slot to go stale: the control thread then
//! holds and lands (the mocap-stale failsafe).

use flocktime::Duration;
use std::sync::atomic::Ordering;

use super::wires::MocapPorts;

/// Receive timeout per call (the stop flag is checked at least this often).
pub const MOCAP_RECV_TIMEOUT: Duration = Duration::from_millis(20);

/// The mocap thread body. Returns the source's counters at stop or when it ends.
pub fn run_mocap_thread(
    mut src: Box<dyn vicon::MocapSource + Send>,
    ports: &MocapPorts,
) -> vicon::RxStats {
    let mut transient = 0u64;
    let mut polls = 0u64;
    let mut conflicts_logged = 0u64;
    let mut logged_at: Option<flocktime::Instant> = None;
    while !ports.life.stopping() {
        polls += 1;
        if polls % 200 == 0 {
            if let Ok(mut g) = ports.counters.mocap_rx.lock() {
                *g = src.stats();
            }
        }
        match src.recv_timeout(MOCAP_RECV_TIMEOUT) {
            Ok(Some(frame)) => {
                ports.slot.publish(frame);
                ports.counters.mocap_frames.fetch_add(1, Ordering::Relaxed);
                ports.control_bell.ring();
            }
            Ok(None) => {}
            Err(e) if e.is_transient() => {
                transient += 1;
                if transient.is_power_of_two() {
                    tracing::warn!(error = %e, count = transient, "mocap source error (retrying)");
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                tracing::error!(error = %e, "mocap source ended: poses will go stale (hold, then land)");
                break;
            }
        }
        // From the source's counters, not the frames: when conflicts keep every frame out (two
        // senders from the start), no frame carries them to the control side, and this log
        // line is what says why the bodies are "not seen".
        let i = src.stats().integrity;
        if let (true, Some(c)) = (i.conflicts() > conflicts_logged, i.last) {
            // Say who, at most once a second (the control side notes the failsafe).
            let due = logged_at.map_or(true, |t| {
                c.at.saturating_duration_since(t) >= Duration::from_secs(1)
            });
            if due {
                tracing::warn!(
                    kind = c.kind.name(),
                    from = %c.from,
                    stream = ?c.stream,
                    frame_no = c.frame_no,
                    stream_frame_no = c.stream_frame_no,
                    second_sender = i.second_sender,
                    frame_jumps = i.frame_jumps,
                    body_conflicts = i.body_conflicts,
                    "mocap conflict: ignored ({})",
                    if c.stream.is_some() {
                        "the established stream is kept"
                    } else {
                        "no stream is believed while two senders compete"
                    }
                );
                logged_at = Some(c.at);
                conflicts_logged = i.conflicts();
            }
        }
    }
    let stats = src.stats();
    if let Ok(mut g) = ports.counters.mocap_rx.lock() {
        *g = stats;
    }
    stats
}
