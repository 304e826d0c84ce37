//! The recorder thread and its bounded, allocation-free feed. The control thread takes a
//! preallocated [`TickFrame`] from a free pool, fills it with `clone_from` and hands it over; when
//! the pool is empty (recorder behind) the tick is dropped and counted — control never blocks.
//! The recorder writes the run folder: `ticks.csv`, `trust.csv`, `events.jsonl` (state changes
//! and mission actions), with the writers of `crate::record`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender};
use flocktime::Duration;

use super::shared::UavLink;
use crate::control::tick::{TickRecord, UavRecord};
use crate::ground::TickInputsRecord;
use crate::mission::{Actions, MissionState};
use crate::record::{EventsWriter, RecordError, TickRow, TicksWriter, TrustRow, TrustWriter};

/// One tick as the recorder gets it.
#[derive(Debug, Clone)]
pub struct TickFrame {
    /// Time since the run started, s.
    pub t_s: f64,
    /// Mission state.
    pub state: MissionState,
    /// Actions of this tick.
    pub actions: Actions,
    /// Per UAV.
    pub uavs: Vec<UavRecord>,
    /// Per UAV link quality.
    pub link_quality: Vec<f64>,
    /// Per edge τ.
    pub edge_tau: Vec<f64>,
    /// Per edge d.
    pub edge_d: Vec<f64>,
    /// The tick's inputs.
    pub inputs: TickInputsRecord,
}

/// The control side of the feed.
#[derive(Debug)]
pub struct RecordSender {
    free: Receiver<Box<TickFrame>>,
    full: Sender<Box<TickFrame>>,
}

/// The recorder side of the feed.
#[derive(Debug)]
pub struct RecordReceiver {
    free: Sender<Box<TickFrame>>,
    full: Receiver<Box<TickFrame>>,
}

/// A feed of `capacity` preallocated frames shaped like `template`.
pub fn record_channel(template: &TickFrame, capacity: usize) -> (RecordSender, RecordReceiver) {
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
        },
        RecordReceiver {
            free: free_tx,
            full: full_rx,
        },
    )
}

impl RecordSender {
    /// Take a free frame and fill it from the tick's record (or count a drop in `dropped`).
    pub fn begin(
        &mut self,
        t_s: f64,
        rec: &TickRecord,
        links: &[UavLink],
        dropped: &AtomicU64,
    ) -> Option<Box<TickFrame>> {
        let Ok(mut f) = self.free.try_recv() else {
            dropped.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        f.t_s = t_s;
        f.state = rec.state;
        f.actions = rec.actions;
        f.uavs.clone_from(&rec.uavs);
        f.edge_tau.clone_from(&rec.edge_tau);
        f.edge_d.clone_from(&rec.edge_d);
        f.link_quality.clear();
        f.link_quality
            .extend(links.iter().map(|l| f64::from(l.quality)));
        Some(f)
    }

    /// Add the tick's inputs and hand the frame to the recorder.
    pub fn finish(
        &mut self,
        mut f: Box<TickFrame>,
        inputs: &TickInputsRecord,
        dropped: &AtomicU64,
    ) {
        f.inputs.clone_from(inputs);
        if self.full.try_send(f).is_err() {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A frame shaped like a tick's record and inputs.
pub fn template_frame(rec: &TickRecord, inputs: &TickInputsRecord) -> TickFrame {
    TickFrame {
        t_s: 0.0,
        state: rec.state,
        actions: Actions::new(),
        uavs: rec.uavs.clone(),
        link_quality: vec![0.0; rec.uavs.len()],
        edge_tau: rec.edge_tau.clone(),
        edge_d: rec.edge_d.clone(),
        inputs: inputs.clone(),
    }
}

/// What the recorder wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecorderSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// Ticks written.
    pub ticks: u64,
    /// Events written.
    pub events: u64,
}

struct Writers {
    ticks: TicksWriter,
    trust: TrustWriter,
    events: EventsWriter,
}

fn write_frame(
    w: &mut Writers,
    f: &TickFrame,
    edges: &[(usize, usize)],
    last_state: &mut Option<MissionState>,
) -> Result<u64, RecordError> {
    let mut events = 0;
    for (i, u) in f.uavs.iter().enumerate() {
        w.ticks.write(&TickRow {
            t_s: f.t_s,
            uav: i,
            state: f.state.name(),
            pos_m: [u.pos_m.x, u.pos_m.y, u.pos_m.z],
            vel_mps: [u.vel_mps.x, u.vel_mps.y, u.vel_mps.z],
            true_pos_m: None,
            e_m: [u.e_m.x, u.e_m.y],
            r_mps: [u.r_mps.x, u.r_mps.y],
            u_mps2: [u.u_mps2.x, u.u_mps2.y],
            roll_deg: u.cmd.roll_deg,
            pitch_deg: u.cmd.pitch_deg,
            yawrate_dps: u.cmd.yaw_rate_dps,
            thrust_pwm: f64::from(u.cmd.thrust_pwm),
            link_quality: f.link_quality.get(i).copied().unwrap_or(0.0),
        })?;
    }
    for (e, &(i, j)) in edges.iter().enumerate() {
        w.trust.write(&TrustRow {
            t_s: f.t_s,
            i,
            j,
            tau: f.edge_tau.get(e).copied().unwrap_or(1.0),
            d: f.edge_d.get(e).copied().unwrap_or(1.0),
        })?;
    }
    if *last_state != Some(f.state) {
        w.events.write(
            f.t_s,
            "state",
            serde_json::json!({ "state": f.state.name() }),
        )?;
        *last_state = Some(f.state);
        events += 1;
    }
    for a in f.actions.iter() {
        w.events.write(
            f.t_s,
            "action",
            serde_json::json!({ "action": format!("{a:?}") }),
        )?;
        events += 1;
    }
    Ok(events)
}

/// The recorder thread body: write frames into `dir` until the control side hangs up. Edges
/// are (i, j) per CSR edge.
pub fn run_recorder_thread(
    rx: RecordReceiver,
    dir: &Path,
    edges: &[(usize, usize)],
) -> Result<RecorderSummary, RecordError> {
    crate::record::create_run_dir(dir)?;
    let mut w = Writers {
        ticks: TicksWriter::create(&dir.join("ticks.csv"))?,
        trust: TrustWriter::create(&dir.join("trust.csv"))?,
        events: EventsWriter::create(&dir.join("events.jsonl"))?,
    };
    let mut summary = RecorderSummary {
        dir: dir.to_path_buf(),
        ..RecorderSummary::default()
    };
    let mut last_state = None;
    loop {
        match rx.full.recv_timeout(Duration::from_millis(100)) {
            Ok(f) => {
                summary.events += write_frame(&mut w, &f, edges, &mut last_state)?;
                summary.ticks += 1;
                let _ = rx.free.try_send(f);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    w.ticks.finish()?;
    w.trust.finish()?;
    w.events.finish()?;
    Ok(summary)
}
