//! `inputs.bin` and `uplink.bin`: what `flockd replay` needs to run a recorded flight through
//! the control core again and compare every output. `inputs.bin` holds the run's setup
//! ([`RunSetup`]: time zero, pipeline and script start, pose-quality settings, the control core's
//! settings) and then, per control tick, the core's inputs exactly as it received them
//! ([`StationInputs`]: the mocap frames ingested, each UAV's link status, the operator commands,
//! the kill epoch, the missed deadlines). `uplink.bin` holds, per tick, the radio batches the core
//! produced (`RadioBatch::encode_into`), so replay compares the bytes sent to every lane.
//!
//! Format of `inputs.bin`, version 5, little-endian throughout: magic `FLOCKD-INPUTS\0`, `u32`
//! version, `u32` UAV count N; the setup (time zero, pipeline and script start, what starts the
//! script (`u8`: 0 the operator's take-off, 1 when the swarm is ready), the pose-quality
//! settings, the mission script, the control core's settings: see `RunSetup::write`); then per tick: `u64` time
//! (µs), `u8` frame count F, `u32` frames ingested but not recorded, F × { `u32` frame number,
//! `u64` rx time, opt `u64` server latency, opt `u64` frame period, `u64` conflicted bodies
//! (bit i: body i withheld), `u8` body count, bodies × {
//! `u8` name length, name, 3 × `f64` position, 4 × `f64` quaternion w x y z, `u8` occluded } },
//! N × { `u8` flags (connected, link ok, has RSSI, has battery, has supervisor, has protocol,
//! radio gone, on the spare dongle),
//! `f32` quality, `f32` RSSI, `f64` battery, `u16` supervisor, `u32` e-stops, `u8` CRTP protocol
//! version, `u32` ms since it last answered, `u32` telemetry packets received, `u32` the last one's Crazyflie timestamp (ms) }, `u8` command count, commands ×
//! `u8` code (9, a go-to: + `u16` UAV, 3 × `i32` target mm, `u32` ms; 10, one UAV lands: + `u16` UAV; 11, a formation offset: + `u16` UAV, 2 × `i32` mm), `u64` kill epoch, `u32` control deadlines missed since the previous tick. "opt" is a `u8` flag then the value (0 if absent).
//! Floats are stored as their bits. `uplink.bin`: magic `FLOCKD-UPLINK\0`, `u32` version 2, then
//! per tick `u32` byte count and the lanes' encoded batches (per lane: `u64` kill epoch, `u8`
//! links, per link the setpoint, unicast pose and command frames each as `u8` length + bytes,
//! then `u8` broadcast count and each broadcast as `u8` length + bytes).

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use flockd_core::station::{
    FrameHeader, LinkLostAction, LinkStatus, PoseStream, RadioBatch, Route, StationConfig,
    StationInputs, UplinkConfig,
};
use flocktime::{Duration, Instant};
use radio::crtp::intent::ProtocolVersion;

use super::RecordError;
use crate::mission::{OperatorCommand, ScriptEntry, Task};
use flockd_core::pipeline::ScriptTrigger;

/// Magic of `inputs.bin`.
pub const MAGIC: &[u8; 14] = b"FLOCKD-INPUTS\0";
/// Format version of `inputs.bin`; bump it when the layout changes (a test pins the layout).
pub const VERSION: u32 = 6;
/// Magic of `uplink.bin`.
pub const UPLINK_MAGIC: &[u8; 14] = b"FLOCKD-UPLINK\0";
/// Format version of `uplink.bin`.
pub const UPLINK_VERSION: u32 = 2;

fn command_code(c: OperatorCommand) -> u8 {
    match c {
        OperatorCommand::TakeOff => 0,
        OperatorCommand::Land => 1,
        OperatorCommand::EmergencyLand => 2,
        OperatorCommand::Kill => 3,
        OperatorCommand::SwitchTask(Task::Waypoint) => 4,
        OperatorCommand::SwitchTask(Task::Consensus) => 5,
        OperatorCommand::Quit => 6,
        OperatorCommand::Reset => 7,
        OperatorCommand::Acknowledge => 8,
        OperatorCommand::GoTo { .. } => 9,
        OperatorCommand::LandUav { .. } => 10,
        OperatorCommand::SetOffset { .. } => 11,
    }
}

/// A command: its code, and for a go-to (code 9) `u16` UAV, 3 × `i32` target mm, `u32` ms; for
/// a one-UAV landing (code 10) `u16` UAV; for a formation offset (code 11) `u16` UAV, 2 × `i32`
/// mm.
fn write_command(o: &mut Out, c: OperatorCommand) {
    o.u8(command_code(c));
    if let OperatorCommand::GoTo {
        uav,
        pos_mm,
        duration_ms,
    } = c
    {
        o.u16(uav);
        for v in pos_mm {
            o.u32(u32::from_le_bytes(v.to_le_bytes()));
        }
        o.u32(duration_ms);
    }
    if let OperatorCommand::LandUav { uav } = c {
        o.u16(uav);
    }
    if let OperatorCommand::SetOffset { uav, offset_mm } = c {
        o.u16(uav);
        for v in offset_mm {
            o.u32(u32::from_le_bytes(v.to_le_bytes()));
        }
    }
}

fn read_command<R: Read>(i: &mut In<R>) -> Result<Option<OperatorCommand>, InputsError> {
    let code = i.u8()?;
    if code == 10 {
        return Ok(Some(OperatorCommand::LandUav { uav: i.u16()? }));
    }
    if code == 11 {
        let uav = i.u16()?;
        let mut offset_mm = [0i32; 2];
        for v in &mut offset_mm {
            *v = i32::from_le_bytes(i.u32()?.to_le_bytes());
        }
        return Ok(Some(OperatorCommand::SetOffset { uav, offset_mm }));
    }
    if code != 9 {
        return Ok(command_of(code));
    }
    let uav = i.u16()?;
    let mut pos_mm = [0i32; 3];
    for v in &mut pos_mm {
        *v = i32::from_le_bytes(i.u32()?.to_le_bytes());
    }
    Ok(Some(OperatorCommand::GoTo {
        uav,
        pos_mm,
        duration_ms: i.u32()?,
    }))
}

fn command_of(code: u8) -> Option<OperatorCommand> {
    Some(match code {
        0 => OperatorCommand::TakeOff,
        1 => OperatorCommand::Land,
        2 => OperatorCommand::EmergencyLand,
        3 => OperatorCommand::Kill,
        4 => OperatorCommand::SwitchTask(Task::Waypoint),
        5 => OperatorCommand::SwitchTask(Task::Consensus),
        6 => OperatorCommand::Quit,
        7 => OperatorCommand::Reset,
        8 => OperatorCommand::Acknowledge,
        _ => return None,
    })
}

fn us(d: Duration) -> u64 {
    u64::try_from(d.as_micros()).unwrap_or(u64::MAX)
}

/// Little-endian appends to a byte buffer.
#[derive(Debug, Default)]
struct Out(Vec<u8>);

impl Out {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn opt_u64(&mut self, v: Option<u64>) {
        self.u8(u8::from(v.is_some()));
        self.u64(v.unwrap_or(0));
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u16(u16::try_from(b.len()).unwrap_or(u16::MAX));
        self.0
            .extend_from_slice(b.get(..usize::from(u16::MAX)).unwrap_or(b));
    }
}

/// Little-endian reads; every read fails cleanly at the end of the input.
struct In<R: Read> {
    r: R,
    tick: usize,
}

impl<R: Read> In<R> {
    fn fill<const N: usize>(&mut self) -> Result<[u8; N], InputsError> {
        let mut b = [0u8; N];
        self.r
            .read_exact(&mut b)
            .map_err(|_| InputsError::Corrupt(self.tick))?;
        Ok(b)
    }
    fn u8(&mut self) -> Result<u8, InputsError> {
        Ok(self.fill::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, InputsError> {
        Ok(u16::from_le_bytes(self.fill()?))
    }
    fn u32(&mut self) -> Result<u32, InputsError> {
        Ok(u32::from_le_bytes(self.fill()?))
    }
    fn u64(&mut self) -> Result<u64, InputsError> {
        Ok(u64::from_le_bytes(self.fill()?))
    }
    fn f32(&mut self) -> Result<f32, InputsError> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn f64(&mut self) -> Result<f64, InputsError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn opt_u64(&mut self) -> Result<Option<u64>, InputsError> {
        let has = self.u8()? != 0;
        let v = self.u64()?;
        Ok(has.then_some(v))
    }
    fn bytes(&mut self) -> Result<Vec<u8>, InputsError> {
        let n = usize::from(self.u16()?);
        let mut v = vec![0u8; n];
        self.r
            .read_exact(&mut v)
            .map_err(|_| InputsError::Corrupt(self.tick))?;
        Ok(v)
    }
}

/// How a run's control core was set up: what replay needs besides `config.yaml`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSetup {
    /// Time zero of the run folder (record times count from it).
    pub t_zero: Instant,
    /// When the pipeline was built.
    pub pipeline_start: Instant,
    /// The mission script's earliest start.
    pub script_start: Instant,
    /// What starts the script's clock.
    pub script_trigger: ScriptTrigger,
    /// Pose-quality settings.
    pub quality: vicon::QualityConfig,
    /// The mission script the run flew (`config.yaml`'s, unless the operator dropped it).
    pub script: Vec<ScriptEntry>,
    /// The control core's settings.
    pub station: StationConfig,
}

impl RunSetup {
    fn write(&self, o: &mut Out) {
        o.u64(self.t_zero.as_micros());
        o.u64(self.pipeline_start.as_micros());
        o.u64(self.script_start.as_micros());
        o.u8(match self.script_trigger {
            ScriptTrigger::OnTakeOff => 0,
            ScriptTrigger::WhenReady => 1,
        });
        let q = &self.quality;
        o.u32(q.stale_after_frames);
        o.u64(us(q.frame_period));
        o.f64(q.max_speed_mps);
        o.f64(q.jump_tolerance_m);
        o.u8(u8::from(q.volume.is_some()));
        let v = q.volume.unwrap_or(vicon::quality::Volume {
            min_m: [0.0; 3],
            max_m: [0.0; 3],
        });
        for x in v.min_m.iter().chain(v.max_m.iter()) {
            o.f64(*x);
        }
        o.opt_u64(q.frozen_after_repeats.map(u64::from));
        o.u32(q.resync_after_frames);
        o.f64(q.alpha);
        o.f64(q.beta);
        o.u16(u16::try_from(self.script.len()).unwrap_or(u16::MAX));
        for e in &self.script {
            o.f64(e.at_s);
            write_command(o, e.command);
        }
        let s = &self.station;
        o.u8(u8::try_from(s.names.len()).unwrap_or(u8::MAX));
        for n in &s.names {
            o.bytes(n.as_bytes());
        }
        let u = &s.uplink;
        o.u8(u8::try_from(u.links_per_lane.len()).unwrap_or(u8::MAX));
        for (k, &l) in u.links_per_lane.iter().enumerate() {
            o.u8(u8::try_from(l).unwrap_or(u8::MAX));
            o.u8(u8::from(u.lane_broadcast.get(k).copied().unwrap_or(true)));
        }
        for r in &u.routes {
            o.u8(u8::try_from(r.lane).unwrap_or(u8::MAX));
            o.u8(u8::try_from(r.link).unwrap_or(u8::MAX));
            o.u8(r.cf_id);
        }
        o.u8(u.proto.0);
        o.u64(u.setpoint_every);
        o.u64(u.pose_every);
        o.u8(match u.pose {
            PoseStream::Off => 0,
            PoseStream::PackedBroadcast => 1,
            PoseStream::Unicast => 2,
        });
        o.u8(match s.link_lost_action {
            LinkLostAction::Swarm => 0,
            LinkLostAction::Uav => 1,
        });
        o.u8(u8::from(s.takeoff_refusal.is_some()));
        o.bytes(s.takeoff_refusal.as_deref().unwrap_or("").as_bytes());
        o.u32(s.overrun_limit);
        o.u8(u8::from(s.onboard_landing));
        o.u32(s.onboard_silence_ms);
    }

    fn read<R: Read>(i: &mut In<R>) -> Result<Self, InputsError> {
        let t_zero = Instant::from_micros(i.u64()?);
        let pipeline_start = Instant::from_micros(i.u64()?);
        let script_start = Instant::from_micros(i.u64()?);
        let script_trigger = match i.u8()? {
            0 => ScriptTrigger::OnTakeOff,
            1 => ScriptTrigger::WhenReady,
            _ => return Err(InputsError::BadHeader),
        };
        let stale_after_frames = i.u32()?;
        let frame_period = Duration::from_micros(i.u64()?);
        let max_speed_mps = i.f64()?;
        let jump_tolerance_m = i.f64()?;
        let has_volume = i.u8()? != 0;
        let mut v = [0.0; 6];
        for x in &mut v {
            *x = i.f64()?;
        }
        let frozen = i.opt_u64()?;
        let quality = vicon::QualityConfig {
            stale_after_frames,
            frame_period,
            max_speed_mps,
            jump_tolerance_m,
            volume: has_volume.then_some(vicon::quality::Volume {
                min_m: [v[0], v[1], v[2]],
                max_m: [v[3], v[4], v[5]],
            }),
            frozen_after_repeats: frozen.map(|f| u32::try_from(f).unwrap_or(u32::MAX)),
            resync_after_frames: i.u32()?,
            alpha: i.f64()?,
            beta: i.f64()?,
        };
        let entries = usize::from(i.u16()?);
        let mut script = Vec::with_capacity(entries);
        for _ in 0..entries {
            let at_s = i.f64()?;
            let command = read_command(i)?.ok_or(InputsError::BadHeader)?;
            script.push(ScriptEntry { at_s, command });
        }
        let n = usize::from(i.u8()?);
        let mut names = Vec::with_capacity(n);
        for _ in 0..n {
            names.push(String::from_utf8_lossy(&i.bytes()?).into_owned());
        }
        let lanes = usize::from(i.u8()?);
        let mut links_per_lane = Vec::with_capacity(lanes);
        let mut lane_broadcast = Vec::with_capacity(lanes);
        for _ in 0..lanes {
            links_per_lane.push(usize::from(i.u8()?));
            lane_broadcast.push(i.u8()? != 0);
        }
        let mut routes = Vec::with_capacity(n);
        for _ in 0..n {
            routes.push(Route {
                lane: usize::from(i.u8()?),
                link: usize::from(i.u8()?),
                cf_id: i.u8()?,
            });
        }
        let proto = ProtocolVersion(i.u8()?);
        let setpoint_every = i.u64()?;
        let pose_every = i.u64()?;
        let pose = match i.u8()? {
            0 => PoseStream::Off,
            1 => PoseStream::PackedBroadcast,
            2 => PoseStream::Unicast,
            _ => return Err(InputsError::BadHeader),
        };
        let link_lost_action = match i.u8()? {
            0 => LinkLostAction::Swarm,
            1 => LinkLostAction::Uav,
            _ => return Err(InputsError::BadHeader),
        };
        let has_refusal = i.u8()? != 0;
        let refusal = String::from_utf8_lossy(&i.bytes()?).into_owned();
        let overrun_limit = i.u32()?;
        let onboard_landing = i.u8()? != 0;
        let onboard_silence_ms = i.u32()?;
        Ok(RunSetup {
            t_zero,
            pipeline_start,
            script_start,
            script_trigger,
            quality,
            script,
            station: StationConfig {
                names,
                uplink: UplinkConfig {
                    routes,
                    links_per_lane,
                    proto,
                    setpoint_every,
                    pose_every,
                    pose,
                    lane_broadcast,
                },
                link_lost_action,
                takeoff_refusal: has_refusal.then_some(refusal),
                overrun_limit,
                onboard_landing,
                onboard_silence_ms,
            },
        })
    }
}

/// Writer of `inputs.bin` and `uplink.bin`.
pub struct InputsWriter {
    path: PathBuf,
    out: BufWriter<File>,
    uplink_path: PathBuf,
    uplink: BufWriter<File>,
    buf: Out,
    batch_buf: Vec<u8>,
}

impl std::fmt::Debug for InputsWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InputsWriter")
            .field("path", &self.path)
            .finish()
    }
}

fn create(path: &Path) -> Result<BufWriter<File>, RecordError> {
    let file = File::create(path).map_err(|e| RecordError::io(path, e))?;
    Ok(BufWriter::with_capacity(1 << 16, file))
}

impl InputsWriter {
    /// Create `dir/inputs.bin` and `dir/uplink.bin` for a run set up as `setup`.
    pub fn create(dir: &Path, setup: &RunSetup) -> Result<Self, RecordError> {
        let path = dir.join("inputs.bin");
        let uplink_path = dir.join("uplink.bin");
        let mut w = InputsWriter {
            out: create(&path)?,
            uplink: create(&uplink_path)?,
            path,
            uplink_path,
            buf: Out(Vec::with_capacity(4096)),
            batch_buf: Vec::with_capacity(1024),
        };
        w.buf.0.extend_from_slice(MAGIC);
        w.buf.u32(VERSION);
        w.buf
            .u32(u32::try_from(setup.station.names.len()).unwrap_or(u32::MAX));
        setup.write(&mut w.buf);
        w.flush_inputs()?;
        let mut head = Vec::with_capacity(18);
        head.extend_from_slice(UPLINK_MAGIC);
        head.extend_from_slice(&UPLINK_VERSION.to_le_bytes());
        w.uplink
            .write_all(&head)
            .map_err(|e| RecordError::io(&w.uplink_path, e))?;
        Ok(w)
    }

    fn flush_inputs(&mut self) -> Result<(), RecordError> {
        let r = self.out.write_all(&self.buf.0);
        self.buf.0.clear();
        r.map_err(|e| RecordError::io(&self.path, e))
    }

    /// Append one tick: the core's inputs and its radio batches.
    pub fn write(&mut self, t: &StationInputs, batches: &[RadioBatch]) -> Result<(), RecordError> {
        write_inputs(&mut self.buf, t);
        self.flush_inputs()?;
        self.batch_buf.clear();
        for b in batches {
            b.encode_into(&mut self.batch_buf);
        }
        self.write_uplink_bytes()
    }

    /// Append one tick whose batches are already encoded (`RadioBatch::encode_into`).
    pub fn write_encoded(&mut self, t: &StationInputs, uplink: &[u8]) -> Result<(), RecordError> {
        write_inputs(&mut self.buf, t);
        self.flush_inputs()?;
        self.batch_buf.clear();
        self.batch_buf.extend_from_slice(uplink);
        self.write_uplink_bytes()
    }

    fn write_uplink_bytes(&mut self) -> Result<(), RecordError> {
        let n = u32::try_from(self.batch_buf.len()).unwrap_or(u32::MAX);
        let r = self
            .uplink
            .write_all(&n.to_le_bytes())
            .and_then(|()| self.uplink.write_all(&self.batch_buf));
        r.map_err(|e| RecordError::io(&self.uplink_path, e))
    }

    /// Flush and close both files.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.out
            .flush()
            .map_err(|e| RecordError::io(&self.path, e))?;
        self.uplink
            .flush()
            .map_err(|e| RecordError::io(&self.uplink_path, e))
    }
}

fn write_inputs(o: &mut Out, t: &StationInputs) {
    o.u64(t.now.as_micros());
    o.u8(u8::try_from(t.frames.len()).unwrap_or(u8::MAX));
    o.u32(t.frames_not_recorded);
    let mut bodies = t.bodies.iter();
    for h in &t.frames {
        o.u32(h.frame_no);
        o.u64(h.rx_time.as_micros());
        o.opt_u64(h.server_latency.map(us));
        o.opt_u64(h.frame_period.map(us));
        o.u64(h.conflicted);
        o.u8(h.bodies);
        for b in bodies.by_ref().take(usize::from(h.bodies)) {
            let name = b.name.as_str().as_bytes();
            o.u8(u8::try_from(name.len()).unwrap_or(u8::MAX));
            o.0.extend_from_slice(name);
            for v in b.pos_m {
                o.f64(v);
            }
            for v in [b.quat.w, b.quat.x, b.quat.y, b.quat.z] {
                o.f64(v);
            }
            o.u8(u8::from(b.occluded));
        }
    }
    for l in &t.links {
        let flags = u8::from(l.connected)
            | u8::from(l.link_ok) << 1
            | u8::from(l.rssi_dbm.is_some()) << 2
            | u8::from(l.battery_v.is_some()) << 3
            | u8::from(l.supervisor.is_some()) << 4
            | u8::from(l.proto.is_some()) << 5
            | u8::from(l.radio_gone) << 6
            | u8::from(l.on_spare) << 7;
        o.u8(flags);
        o.f32(l.quality);
        o.f32(l.rssi_dbm.unwrap_or(0.0));
        o.f64(l.battery_v.unwrap_or(0.0));
        o.u16(l.supervisor.unwrap_or(0));
        o.u32(l.estops_acked);
        o.u8(l.proto.unwrap_or(0));
        o.u32(l.silent_ms);
        o.u32(l.telemetry);
        o.u32(l.telemetry_ts_ms);
    }
    o.u8(u8::try_from(t.commands.len()).unwrap_or(u8::MAX));
    for c in &t.commands {
        write_command(o, *c);
    }
    o.u64(t.kill_epoch);
    o.u32(t.missed_deadlines);
}

/// Why an inputs file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputsError {
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Not an inputs file of this version.
    #[error("not a flockd inputs file of version {VERSION} (the run was recorded by another flockd version, or the file is damaged)")]
    BadHeader,
    /// The file ends inside a record, or holds an unknown code.
    #[error("corrupt record at tick {0}")]
    Corrupt(usize),
}

/// Reader of `inputs.bin` (and `uplink.bin` beside it).
pub struct InputsReader {
    r: In<BufReader<File>>,
    uplink: Option<In<BufReader<File>>>,
    setup: RunSetup,
}

impl std::fmt::Debug for InputsReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InputsReader")
            .field("tick", &self.r.tick)
            .finish()
    }
}

impl InputsReader {
    /// Open `dir/inputs.bin` (and `dir/uplink.bin` if present) and read the setup.
    pub fn open(dir: &Path) -> Result<Self, InputsError> {
        let mut r = In {
            r: BufReader::new(File::open(dir.join("inputs.bin"))?),
            tick: 0,
        };
        let magic: [u8; 14] = r.fill().map_err(|_| InputsError::BadHeader)?;
        let ver = r.u32().map_err(|_| InputsError::BadHeader)?;
        if &magic != MAGIC || ver != VERSION {
            return Err(InputsError::BadHeader);
        }
        let n = r.u32().map_err(|_| InputsError::BadHeader)?;
        let setup = RunSetup::read(&mut r).map_err(|_| InputsError::BadHeader)?;
        if setup.station.names.len() != n as usize {
            return Err(InputsError::BadHeader);
        }
        let uplink = match File::open(dir.join("uplink.bin")) {
            Ok(f) => {
                let mut u = In {
                    r: BufReader::new(f),
                    tick: 0,
                };
                let m: [u8; 14] = u.fill().map_err(|_| InputsError::BadHeader)?;
                let v = u.u32().map_err(|_| InputsError::BadHeader)?;
                if &m != UPLINK_MAGIC || v != UPLINK_VERSION {
                    return Err(InputsError::BadHeader);
                }
                Some(u)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(e.into()),
        };
        Ok(InputsReader { r, uplink, setup })
    }

    /// The run's setup.
    pub fn setup(&self) -> &RunSetup {
        &self.setup
    }

    /// True when `uplink.bin` was there.
    pub fn has_uplink(&self) -> bool {
        self.uplink.is_some()
    }

    /// Read the next tick into `out` and its recorded uplink bytes into `uplink` (left empty
    /// without `uplink.bin`); `Ok(false)` at the end of the file.
    pub fn next_into(
        &mut self,
        out: &mut StationInputs,
        uplink: &mut Vec<u8>,
    ) -> Result<bool, InputsError> {
        let mut first = [0u8; 1];
        if self.r.r.read(&mut first)? == 0 {
            return Ok(false);
        }
        let rest: [u8; 7] = self.r.fill()?;
        let mut t = [0u8; 8];
        t[0] = first[0];
        t[1..].copy_from_slice(&rest);
        out.now = Instant::from_micros(u64::from_le_bytes(t));
        let nf = self.r.u8()?;
        out.frames_not_recorded = self.r.u32()?;
        out.frames.clear();
        out.bodies.clear();
        for _ in 0..nf {
            let frame_no = self.r.u32()?;
            let rx_time = Instant::from_micros(self.r.u64()?);
            let server_latency = self.r.opt_u64()?.map(Duration::from_micros);
            let frame_period = self.r.opt_u64()?.map(Duration::from_micros);
            let conflicted = self.r.u64()?;
            let nb = self.r.u8()?;
            for _ in 0..nb {
                let len = usize::from(self.r.u8()?);
                let mut name = vec![0u8; len];
                self.r
                    .r
                    .read_exact(&mut name)
                    .map_err(|_| InputsError::Corrupt(self.r.tick))?;
                let name = std::str::from_utf8(&name)
                    .ok()
                    .and_then(|s| vicon::BodyName::from_str(s).ok())
                    .ok_or(InputsError::Corrupt(self.r.tick))?;
                let pos_m = [self.r.f64()?, self.r.f64()?, self.r.f64()?];
                let quat = vicon::Quat {
                    w: self.r.f64()?,
                    x: self.r.f64()?,
                    y: self.r.f64()?,
                    z: self.r.f64()?,
                };
                let occluded = self.r.u8()? != 0;
                out.bodies.push(vicon::Body {
                    name,
                    pos_m,
                    quat,
                    occluded,
                });
            }
            out.frames.push(FrameHeader {
                frame_no,
                rx_time,
                server_latency,
                frame_period,
                bodies: nb,
                conflicted,
            });
        }
        for l in out.links.iter_mut() {
            let flags = self.r.u8()?;
            let quality = self.r.f32()?;
            let rssi = self.r.f32()?;
            let battery = self.r.f64()?;
            let sup = self.r.u16()?;
            *l = LinkStatus {
                connected: flags & 1 != 0,
                link_ok: flags & 2 != 0,
                quality,
                rssi_dbm: (flags & 4 != 0).then_some(rssi),
                battery_v: (flags & 8 != 0).then_some(battery),
                supervisor: (flags & 16 != 0).then_some(sup),
                estops_acked: self.r.u32()?,
                proto: None,
                silent_ms: 0,
                radio_gone: flags & 64 != 0,
                on_spare: flags & 128 != 0,
                telemetry: 0,
                telemetry_ts_ms: 0,
            };
            let proto = self.r.u8()?;
            l.proto = (flags & 32 != 0).then_some(proto);
            l.silent_ms = self.r.u32()?;
            l.telemetry = self.r.u32()?;
            l.telemetry_ts_ms = self.r.u32()?;
        }
        let nc = self.r.u8()?;
        out.commands.clear();
        for _ in 0..nc {
            let c = read_command(&mut self.r)?;
            out.commands
                .push(c.ok_or(InputsError::Corrupt(self.r.tick))?);
        }
        out.kill_epoch = self.r.u64()?;
        out.missed_deadlines = self.r.u32()?;
        uplink.clear();
        if let Some(u) = self.uplink.as_mut() {
            u.tick = self.r.tick;
            let n = u.u32()? as usize;
            uplink.resize(n, 0);
            u.r.read_exact(uplink)
                .map_err(|_| InputsError::Corrupt(self.r.tick))?;
        }
        self.r.tick += 1;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_round_trips() {
        for c in [
            OperatorCommand::TakeOff,
            OperatorCommand::Land,
            OperatorCommand::EmergencyLand,
            OperatorCommand::Kill,
            OperatorCommand::SwitchTask(Task::Waypoint),
            OperatorCommand::SwitchTask(Task::Consensus),
            OperatorCommand::Quit,
            OperatorCommand::Reset,
            OperatorCommand::Acknowledge,
        ] {
            assert_eq!(command_of(command_code(c)), Some(c));
        }
        let goto = OperatorCommand::GoTo {
            uav: 2,
            pos_mm: [-500, 250, 1000],
            duration_ms: 2000,
        };
        let mut o = Out::default();
        write_command(&mut o, goto);
        let mut i = In {
            r: o.0.as_slice(),
            tick: 0,
        };
        assert_eq!(read_command(&mut i).unwrap(), Some(goto));
        assert_eq!(command_of(42), None);
    }
}
