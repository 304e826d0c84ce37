//! Recording the control ticks: the [`RecordSink`] seam the control shell feeds every tick
//! ([`TickView`]: record, link status, the core's inputs and radio batches), and the live
//! implementation — a bounded, allocation-free feed to the recorder thread. The control thread
//! takes a preallocated [`TickFrame`] from a free pool, fills it with `clone_from` and hands it
//! over; when the pool is empty (recorder behind) the tick is dropped and counted — control
//! never blocks. The recorder thread writes the run folder with `crate::record::run::RunRecorder`,
//! exactly as `flockd sim` does (README "Record format"), so a live run can be replayed.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender};
use flockd_core::station::{Failsafe, LinkStatus, RadioBatch, StationInputs};
use flocktime::Duration;

use super::wires::Counters;
use crate::control::tick::TickRecord;
use crate::ground::TickInputsRecord;
use crate::record::run::{rel_s, RunRecorder};

/// One control tick as the control shell hands it to a sink.
#[derive(Debug, Clone, Copy)]
pub struct TickView<'a> {
    /// Time since the run's time zero, s.
    pub t_s: f64,
    /// The tick record.
    pub record: &'a TickRecord,
    /// Per UAV link status.
    pub links: &'a [LinkStatus],
    /// The pipeline's inputs (measurements, link gate, events).
    pub inputs: &'a TickInputsRecord,
    /// The control core's inputs (what replay feeds back).
    pub station: &'a StationInputs,
    /// The radio batches of every lane.
    pub batches: &'a [RadioBatch],
    /// The failsafes that fired in this tick.
    pub failsafes: &'a [Failsafe],
    /// The pose-quality counters so far.
    pub quality: vicon::quality::QualityStats,
    /// Every body's estimate and counters so far.
    pub bodies: &'a [vicon::quality::BodyEstimate],
}

/// Where the control shell records its ticks. Must never block the control loop.
pub trait RecordSink: Send {
    /// Record one tick.
    fn record(&mut self, v: &TickView<'_>);
}

/// One tick as the recorder thread gets it.
#[derive(Debug, Clone)]
pub struct TickFrame {
    /// The tick's record (state, actions, per-UAV and per-edge values).
    pub record: TickRecord,
    /// Per UAV link status.
    pub links: Vec<LinkStatus>,
    /// The control core's inputs.
    pub station: StationInputs,
    /// The radio batches, encoded (`RadioBatch::encode_into`).
    pub uplink: Vec<u8>,
    /// The failsafes that fired in this tick, and in ticks dropped before it.
    pub failsafes: Vec<Failsafe>,
    /// The pose-quality counters so far.
    pub quality: vicon::quality::QualityStats,
    /// Every body's estimate and counters so far.
    pub bodies: Vec<vicon::quality::BodyEstimate>,
}

/// The control side of the feed.
#[derive(Debug)]
pub struct RecordSender {
    free: Receiver<Box<TickFrame>>,
    full: Sender<Box<TickFrame>>,
    counters: Arc<Counters>,
    /// Failsafes of dropped ticks, carried to the next frame that gets through (a failsafe
    /// is never lost with a dropped tick; bounded at [`CARRY_CAP`]).
    carry: Vec<Failsafe>,
}

/// Most failsafes carried over dropped ticks (more are counted as dropped records only).
pub const CARRY_CAP: usize = 64;

/// The recorder side of the feed.
#[derive(Debug)]
pub struct RecordReceiver {
    free: Sender<Box<TickFrame>>,
    full: Receiver<Box<TickFrame>>,
}

/// A feed of `capacity` preallocated frames shaped like `template`; drops are counted in
/// `counters.records_dropped`.
pub fn record_channel(
    template: &TickFrame,
    capacity: usize,
    counters: Arc<Counters>,
) -> (RecordSender, RecordReceiver) {
    let cap = capacity.max(1);
    let (free_tx, free_rx) = channel::bounded(cap);
    let (full_tx, full_rx) = channel::bounded(cap);
    for _ in 0..cap {
        let _ = free_tx.try_send(Box::new(template.clone()));
    }
    (
        RecordSender {
            free: free_rx,
            full: full_tx,
            counters,
            carry: Vec::with_capacity(CARRY_CAP),
        },
        RecordReceiver {
            free: free_tx,
            full: full_rx,
        },
    )
}

impl RecordSink for RecordSender {
    fn record(&mut self, v: &TickView<'_>) {
        for fs in v.failsafes {
            if self.carry.len() < CARRY_CAP {
                self.carry.push(*fs);
            }
        }
        let Ok(mut f) = self.free.try_recv() else {
            self.counters
                .records_dropped
                .fetch_add(1, Ordering::Relaxed);
            return;
        };
        let rec = v.record;
        f.record.now = rec.now;
        f.record.state = rec.state;
        f.record.actions = rec.actions;
        f.record.uavs.clone_from(&rec.uavs);
        f.record.edge_tau.clone_from(&rec.edge_tau);
        f.record.edge_d.clone_from(&rec.edge_d);
        f.links.clear();
        f.links.extend_from_slice(v.links);
        f.station.clone_from(v.station);
        f.uplink.clear();
        for b in v.batches {
            b.encode_into(&mut f.uplink);
        }
        f.failsafes.clear();
        f.failsafes.append(&mut self.carry);
        f.quality = v.quality;
        f.bodies.clear();
        f.bodies.extend_from_slice(v.bodies);
        if let Err(e) = self.full.try_send(f) {
            // Only when the recorder is gone: keep its failsafes for the log (the frame goes).
            let mut f = e.into_inner();
            self.carry.append(&mut f.failsafes);
            self.carry.truncate(CARRY_CAP);
            self.counters
                .records_dropped
                .fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A frame shaped like a tick of `n` UAVs with this record (room for two mocap frames of
/// `max_bodies` bodies and a kilobyte of radio batches, so steady state does not allocate).
pub fn template_frame(rec: &TickRecord, n: usize, max_bodies: usize) -> TickFrame {
    let mut station = StationInputs::with_uavs(n);
    station.bodies.reserve(2 * max_bodies);
    TickFrame {
        record: rec.clone(),
        links: vec![LinkStatus::default(); n],
        station,
        uplink: Vec::with_capacity(1024),
        failsafes: Vec::with_capacity(CARRY_CAP),
        quality: vicon::quality::QualityStats::default(),
        bodies: Vec::with_capacity(vicon::MAX_BODIES),
    }
}

/// What the recorder wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecorderSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// Ticks written.
    pub ticks: u64,
    /// Ticks received after the run folder failed, not written.
    pub unwritten: u64,
    /// The first write error, if any.
    pub error: Option<String>,
}

/// The recorder thread body: write frames into the run folder (the same format as `flockd sim`:
/// ticks, trust, events, inputs and uplink for replay, summary, plots) until the control side
/// hangs up. A write error (disk full, folder removed) never stops the flight: from then on the
/// frames are taken and counted in `counters.records_unwritten`, the error is kept in
/// `counters.recording_error` for the status view, and at the end a last `recording_failed`
/// event and the summary are attempted.
pub fn run_recorder_thread(
    rx: RecordReceiver,
    mut rec: RunRecorder,
    counters: &Counters,
    fwlog: &Receiver<super::fwlog::FwLogMsg>,
) -> RecorderSummary {
    let mut summary = RecorderSummary {
        dir: rec.dir().to_path_buf(),
        ..RecorderSummary::default()
    };
    let mut last_t_s = 0.0;
    let mut quality = vicon::quality::QualityStats::default();
    let mut bodies: Vec<vicon::quality::BodyEstimate> = Vec::with_capacity(vicon::MAX_BODIES);
    let mut fwlog_failed = false;
    let mut drain_fwlog = |rec: &mut RunRecorder, failed: bool| {
        for m in fwlog.try_iter() {
            if failed || fwlog_failed {
                counters.fwlog_dropped.fetch_add(1, Ordering::Relaxed);
            } else if let Err(e) = rec.firmware_log(&m) {
                // Custom telemetry is not the flight record: said once, then counted.
                tracing::error!(error = %e, "firmware_log not written from here; the flight goes on");
                counters.fwlog_dropped.fetch_add(1, Ordering::Relaxed);
                fwlog_failed = true;
            }
        }
    };
    loop {
        drain_fwlog(&mut rec, summary.error.is_some());
        match rx.full.recv_timeout(Duration::from_millis(100)) {
            Ok(f) => {
                last_t_s = rel_s(f.record.now, rec.meta().t0);
                quality = f.quality;
                bodies.clone_from(&f.bodies);
                if summary.error.is_none() {
                    rec.mocap_quality(f.quality);
                    let r = rec
                        .write_tick(&f.record, &f.station, &f.uplink, None, &f.links)
                        .and_then(|()| rec.failsafes(&f.failsafes));
                    match r {
                        Ok(()) => summary.ticks += 1,
                        Err(e) => {
                            let why = e.to_string();
                            tracing::error!(
                                error = %why,
                                t_s = last_t_s,
                                "recording failed in flight; the flight goes on unrecorded from here"
                            );
                            if let Ok(mut g) = counters.recording_error.lock() {
                                *g = Some(format!("at t={last_t_s:.1}s: {why}"));
                            }
                            summary.error = Some(why);
                        }
                    }
                }
                if summary.error.is_some() {
                    summary.unwritten += 1;
                    counters.records_unwritten.fetch_add(1, Ordering::Relaxed);
                    for fs in &f.failsafes {
                        // Not in events.jsonl any more: at least in the log.
                        tracing::warn!(cause = fs.cause.name(), "failsafe not recorded");
                    }
                }
                let _ = rx.free.try_send(f);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    drain_fwlog(&mut rec, summary.error.is_some());
    if let Some(why) = &summary.error {
        let _ = rec.event(
            last_t_s,
            "recording_failed",
            serde_json::json!({ "error": why, "ticks_written": summary.ticks, "ticks_unwritten": summary.unwritten }),
        );
    }
    let rx_stats = counters.mocap_rx.lock().map(|g| *g).unwrap_or_default();
    let end = serde_json::json!({
        "mode": "live",
        "ticks": summary.ticks,
        "ticks_unwritten": summary.unwritten,
        "firmware_log_dropped": counters.fwlog_dropped.load(Ordering::Relaxed),
        "recording_error": summary.error,
        "mocap": crate::record::summary::mocap_counters(&quality, Some(&rx_stats), &bodies),
    });
    if let Err(e) = rec.finish(end) {
        tracing::error!(error = %e, "the run folder could not be finished (summary, plots)");
        if summary.error.is_none() {
            summary.error = Some(e.to_string());
        }
    }
    summary
}
