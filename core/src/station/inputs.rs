//! [`StationInputs`]: everything one control tick consumed, as the control core received it —
//! the mocap frames ingested since the previous tick (headers and bodies, flattened), each UAV's
//! link status, the operator commands, the kill epoch and the missed deadlines. Feeding these through
//! a new [`super::ControlCore`] built from the same config reproduces the run exactly, radio
//! batches included (`flockd replay`). Storage is reused from tick to tick (`clone_from`).

use flocktime::{Duration, Instant};

use super::{LinkStatus, TickIn, MAX_COMMANDS_PER_TICK};
use crate::mission::OperatorCommand;

/// Most frames one tick's record holds; more are ingested but counted as not recorded.
pub const MAX_RECORDED_FRAMES: usize = 8;

/// One ingested mocap frame without its bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameHeader {
    /// The mocap frame number.
    pub frame_no: u32,
    /// Host receive time.
    pub rx_time: Instant,
    /// Latency the server reported.
    pub server_latency: Option<Duration>,
    /// Frame period the server reported.
    pub frame_period: Option<Duration>,
    /// How many bodies follow in [`StationInputs::bodies`].
    pub bodies: u8,
    /// Bodies withheld for a conflict ([`vicon::MocapFrame::conflicted`]).
    pub conflicted: u64,
}

/// One tick's inputs.
#[derive(Debug, PartialEq)]
pub struct StationInputs {
    /// Tick time.
    pub now: Instant,
    /// Frames ingested since the previous tick, in order.
    pub frames: Vec<FrameHeader>,
    /// Their bodies, frame after frame.
    pub bodies: Vec<vicon::Body>,
    /// Frames ingested but not recorded (more than [`MAX_RECORDED_FRAMES`]): a replay of this
    /// tick cannot be exact.
    pub frames_not_recorded: u32,
    /// Per UAV link status.
    pub links: Vec<LinkStatus>,
    /// Operator commands.
    pub commands: Vec<OperatorCommand>,
    /// Kill epoch.
    pub kill_epoch: u64,
    /// Control deadlines missed since the previous tick.
    pub missed_deadlines: u32,
    sealed: bool,
}

impl Clone for StationInputs {
    fn clone(&self) -> Self {
        let mut c = StationInputs::with_uavs(self.links.len());
        c.clone_from(self);
        c
    }

    fn clone_from(&mut self, o: &Self) {
        self.now = o.now;
        self.frames.clone_from(&o.frames);
        self.bodies.clone_from(&o.bodies);
        self.frames_not_recorded = o.frames_not_recorded;
        self.links.clone_from(&o.links);
        self.commands.clone_from(&o.commands);
        self.kill_epoch = o.kill_epoch;
        self.missed_deadlines = o.missed_deadlines;
        self.sealed = o.sealed;
    }
}

impl StationInputs {
    /// An empty record for `n` UAVs.
    pub fn with_uavs(n: usize) -> Self {
        StationInputs {
            now: Instant::ZERO,
            frames: Vec::with_capacity(MAX_RECORDED_FRAMES),
            bodies: Vec::with_capacity(4 * vicon::MAX_BODIES),
            frames_not_recorded: 0,
            links: vec![LinkStatus::default(); n],
            commands: Vec::with_capacity(MAX_COMMANDS_PER_TICK),
            kill_epoch: 0,
            missed_deadlines: 0,
            sealed: false,
        }
    }

    /// Mocap frames ingested since the previous tick (recorded or not).
    pub fn frame_count(&self) -> usize {
        self.frames.len() + usize::try_from(self.frames_not_recorded).unwrap_or(usize::MAX)
    }

    fn open(&mut self) {
        if self.sealed {
            self.sealed = false;
            self.frames.clear();
            self.bodies.clear();
            self.frames_not_recorded = 0;
        }
    }

    pub(super) fn push_frame(&mut self, f: &vicon::MocapFrame) {
        self.open();
        let bodies = f.bodies.as_slice();
        if self.frames.len() >= MAX_RECORDED_FRAMES
            || self.bodies.len() + bodies.len() > self.bodies.capacity()
        {
            self.frames_not_recorded = self.frames_not_recorded.saturating_add(1);
            return;
        }
        self.frames.push(FrameHeader {
            frame_no: f.frame_no,
            rx_time: f.rx_time,
            server_latency: f.server_latency,
            frame_period: f.frame_period,
            bodies: u8::try_from(bodies.len()).unwrap_or(u8::MAX),
            conflicted: f.conflicted,
        });
        self.bodies.extend_from_slice(bodies);
    }

    pub(super) fn set_tick(&mut self, now: Instant, inp: &TickIn<'_>) {
        self.open();
        self.now = now;
        for (i, l) in self.links.iter_mut().enumerate() {
            *l = inp.links.get(i).copied().unwrap_or_default();
        }
        self.commands.clear();
        self.commands
            .extend(inp.commands.iter().take(MAX_COMMANDS_PER_TICK).copied());
        self.kill_epoch = inp.kill_epoch;
        self.missed_deadlines = inp.missed_deadlines;
        self.sealed = true;
    }

    /// The recorded frames, rebuilt (for replay).
    pub fn frames_into(&self, out: &mut Vec<vicon::MocapFrame>) {
        out.clear();
        let mut rest = self.bodies.as_slice();
        for h in &self.frames {
            let (mine, tail) = rest.split_at(usize::from(h.bodies).min(rest.len()));
            rest = tail;
            let mut f = vicon::MocapFrame {
                frame_no: h.frame_no,
                rx_time: h.rx_time,
                server_latency: h.server_latency,
                frame_period: h.frame_period,
                conflicted: h.conflicted,
                ..vicon::MocapFrame::default()
            };
            for b in mine {
                let _ = f.bodies.push(*b);
            }
            out.push(f);
        }
    }

    /// The tick's inputs as the core takes them (for replay).
    pub fn tick_in(&self) -> TickIn<'_> {
        TickIn {
            links: &self.links,
            commands: &self.commands,
            kill_epoch: self.kill_epoch,
            missed_deadlines: self.missed_deadlines,
        }
    }
}
