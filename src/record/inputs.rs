//! `inputs.bin`: the exact inputs of every control tick (time, per-UAV measurements and link
//! health, events, leader), so `flockd replay` can feed them through the controller and mission
//! stages again and compare the outputs bit for bit.
//!
//! Format, version 1, all little-endian: the magic `FLOCKD-INPUTS\0`, `u32` version, `u32` UAV
//! count N; then per tick: `u64` time (µs), leader position/velocity/acceleration (6 × `f64`),
//! N × { position (3 × f64), velocity (3 × f64), yaw (f64), valid (u8), link_ok (u8),
//! battery_low (u8) }, `u8` event count, events × { kind (u8), code (u8), index (u32) }.
//! Floats are stored as their bits, so nothing is rounded.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use flocktime::Instant;
use nalgebra::{Vector2, Vector3};

use super::RecordError;
use crate::control::tick::{LinkHealth, UavMeasurement};
use crate::control::Leader;
use crate::ground::TickInputsRecord;
use crate::mission::{Event, OperatorCommand, PreflightFailure, Task};

/// File magic.
pub const MAGIC: &[u8; 14] = b"FLOCKD-INPUTS\0";
/// Format version; bump it when the layout changes (a test pins the layout).
pub const VERSION: u32 = 1;

fn encode_event(e: &Event) -> [u8; 6] {
    let (kind, code, idx): (u8, u8, u32) = match *e {
        Event::Tick => (0, 0, 0),
        Event::Operator(c) => (
            1,
            match c {
                OperatorCommand::TakeOff => 0,
                OperatorCommand::Land => 1,
                OperatorCommand::EmergencyLand => 2,
                OperatorCommand::Kill => 3,
                OperatorCommand::SwitchTask(Task::Waypoint) => 4,
                OperatorCommand::SwitchTask(Task::Consensus) => 5,
                OperatorCommand::Quit => 6,
                OperatorCommand::Reset => 7,
            },
            0,
        ),
        Event::LinkLost => (2, 0, 0),
        Event::LinkRestored => (3, 0, 0),
        Event::MocapStale => (4, 0, 0),
        Event::MocapFresh => (5, 0, 0),
        Event::BatteryLow => (6, 0, 0),
        Event::LoopOverrun => (7, 0, 0),
        Event::PreflightPassed => (8, 0, 0),
        Event::PreflightFailed(f) => {
            let (c, i) = match f {
                PreflightFailure::NotConnected(i) => (0, i),
                PreflightFailure::NotTracked(i) => (1, i),
                PreflightFailure::BatteryLow(i) => (2, i),
                PreflightFailure::RadioBudget => (3, 0),
                PreflightFailure::Timeout => (4, 0),
                PreflightFailure::FaultDuringPreflight => (5, 0),
                PreflightFailure::Locked(i) => (6, i),
            };
            (9, c, u32::try_from(i).unwrap_or(u32::MAX))
        }
    };
    let i = idx.to_le_bytes();
    [kind, code, i[0], i[1], i[2], i[3]]
}

fn decode_event(b: [u8; 6]) -> Option<Event> {
    let [kind, code, i0, i1, i2, i3] = b;
    let idx = u32::from_le_bytes([i0, i1, i2, i3]) as usize;
    Some(match kind {
        0 => Event::Tick,
        1 => Event::Operator(match code {
            0 => OperatorCommand::TakeOff,
            1 => OperatorCommand::Land,
            2 => OperatorCommand::EmergencyLand,
            3 => OperatorCommand::Kill,
            4 => OperatorCommand::SwitchTask(Task::Waypoint),
            5 => OperatorCommand::SwitchTask(Task::Consensus),
            6 => OperatorCommand::Quit,
            7 => OperatorCommand::Reset,
            _ => return None,
        }),
        2 => Event::LinkLost,
        3 => Event::LinkRestored,
        4 => Event::MocapStale,
        5 => Event::MocapFresh,
        6 => Event::BatteryLow,
        7 => Event::LoopOverrun,
        8 => Event::PreflightPassed,
        9 => Event::PreflightFailed(match code {
            0 => PreflightFailure::NotConnected(idx),
            1 => PreflightFailure::NotTracked(idx),
            2 => PreflightFailure::BatteryLow(idx),
            3 => PreflightFailure::RadioBudget,
            4 => PreflightFailure::Timeout,
            5 => PreflightFailure::FaultDuringPreflight,
            6 => PreflightFailure::Locked(idx),
            _ => return None,
        }),
        _ => return None,
    })
}

/// Writer of `inputs.bin`.
pub struct InputsWriter {
    path: PathBuf,
    out: BufWriter<File>,
    n: usize,
    buf: Vec<u8>,
}

fn put_f(buf: &mut Vec<u8>, v: f64) {
    buf.extend_from_slice(&v.to_bits().to_le_bytes());
}

impl InputsWriter {
    /// Create `path` for `n` UAVs and write the header.
    pub fn create(path: &Path, n: usize) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|e| RecordError::io(path, e))?;
        let mut w = InputsWriter {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, file),
            n,
            buf: Vec::with_capacity(64 + n * 64),
        };
        w.buf.extend_from_slice(MAGIC);
        w.buf.extend_from_slice(&VERSION.to_le_bytes());
        w.buf
            .extend_from_slice(&u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes());
        w.flush_buf()?;
        Ok(w)
    }

    fn flush_buf(&mut self) -> Result<(), RecordError> {
        let r = self.out.write_all(&self.buf);
        self.buf.clear();
        r.map_err(|e| RecordError::io(&self.path, e))
    }

    /// Append one tick's inputs.
    pub fn write(&mut self, t: &TickInputsRecord) -> Result<(), RecordError> {
        self.buf.extend_from_slice(&t.now.as_micros().to_le_bytes());
        let l = &t.leader;
        for v in [
            l.pos_m.x,
            l.pos_m.y,
            l.vel_mps.x,
            l.vel_mps.y,
            l.acc_mps2.x,
            l.acc_mps2.y,
        ] {
            put_f(&mut self.buf, v);
        }
        for i in 0..self.n {
            let m = t.mocap.get(i).copied().unwrap_or_default();
            let h = t.links.get(i).copied().unwrap_or_default();
            for v in m.pos_m.iter().chain(m.vel_mps.iter()) {
                put_f(&mut self.buf, *v);
            }
            put_f(&mut self.buf, m.yaw_rad);
            self.buf.extend_from_slice(&[
                u8::from(m.valid),
                u8::from(h.link_ok),
                u8::from(h.battery_low),
            ]);
        }
        let n_ev = t.events.len().min(usize::from(u8::MAX));
        self.buf.push(u8::try_from(n_ev).unwrap_or(u8::MAX));
        for e in t.events.iter().take(n_ev) {
            self.buf.extend_from_slice(&encode_event(e));
        }
        self.flush_buf()
    }

    /// Flush and close.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.out.flush().map_err(|e| RecordError::io(&self.path, e))
    }
}

/// Why an inputs file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputsError {
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Not an inputs file, or another version.
    #[error("not a flockd inputs file (version {VERSION})")]
    BadHeader,
    /// The file ends inside a record, or holds an unknown event code.
    #[error("corrupt record at tick {0}")]
    Corrupt(usize),
}

/// Reader of `inputs.bin`.
pub struct InputsReader {
    r: BufReader<File>,
    n: usize,
    ticks: usize,
}

impl InputsReader {
    /// Open `path` and check the header.
    pub fn open(path: &Path) -> Result<Self, InputsError> {
        let mut r = BufReader::new(File::open(path)?);
        let mut head = [0u8; 22];
        r.read_exact(&mut head)
            .map_err(|_| InputsError::BadHeader)?;
        let (magic, rest) = head.split_at(14);
        let (ver, n) = rest.split_at(4);
        let ver = u32::from_le_bytes(ver.try_into().map_err(|_| InputsError::BadHeader)?);
        let n = u32::from_le_bytes(n.try_into().map_err(|_| InputsError::BadHeader)?);
        if magic != MAGIC || ver != VERSION {
            return Err(InputsError::BadHeader);
        }
        Ok(InputsReader {
            r,
            n: n as usize,
            ticks: 0,
        })
    }

    /// Number of UAVs.
    pub fn uavs(&self) -> usize {
        self.n
    }

    fn f(&mut self) -> Result<f64, InputsError> {
        let mut b = [0u8; 8];
        self.r
            .read_exact(&mut b)
            .map_err(|_| InputsError::Corrupt(self.ticks))?;
        Ok(f64::from_bits(u64::from_le_bytes(b)))
    }

    /// Read the next tick into `out`; `Ok(false)` at the end of the file.
    pub fn next_into(&mut self, out: &mut TickInputsRecord) -> Result<bool, InputsError> {
        let mut t = [0u8; 8];
        match self.r.read(&mut t[..1])? {
            0 => return Ok(false),
            _ => self
                .r
                .read_exact(&mut t[1..])
                .map_err(|_| InputsError::Corrupt(self.ticks))?,
        }
        out.now = Instant::from_micros(u64::from_le_bytes(t));
        let mut l = [0.0; 6];
        for v in &mut l {
            *v = self.f()?;
        }
        out.leader = Leader {
            pos_m: Vector2::new(l[0], l[1]),
            vel_mps: Vector2::new(l[2], l[3]),
            acc_mps2: Vector2::new(l[4], l[5]),
        };
        out.mocap.clear();
        out.links.clear();
        for _ in 0..self.n {
            let pos = Vector3::new(self.f()?, self.f()?, self.f()?);
            let vel = Vector3::new(self.f()?, self.f()?, self.f()?);
            let yaw = self.f()?;
            let mut flags = [0u8; 3];
            self.r
                .read_exact(&mut flags)
                .map_err(|_| InputsError::Corrupt(self.ticks))?;
            out.mocap.push(UavMeasurement {
                pos_m: pos,
                vel_mps: vel,
                yaw_rad: yaw,
                valid: flags[0] != 0,
            });
            out.links.push(LinkHealth {
                link_ok: flags[1] != 0,
                battery_low: flags[2] != 0,
            });
        }
        let mut ne = [0u8; 1];
        self.r
            .read_exact(&mut ne)
            .map_err(|_| InputsError::Corrupt(self.ticks))?;
        out.events.clear();
        for _ in 0..ne[0] {
            let mut e = [0u8; 6];
            self.r
                .read_exact(&mut e)
                .map_err(|_| InputsError::Corrupt(self.ticks))?;
            out.events
                .push(decode_event(e).ok_or(InputsError::Corrupt(self.ticks))?);
        }
        self.ticks += 1;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_event_round_trips() {
        let mut all = vec![
            Event::Tick,
            Event::LinkLost,
            Event::LinkRestored,
            Event::MocapStale,
            Event::MocapFresh,
            Event::BatteryLow,
            Event::LoopOverrun,
            Event::PreflightPassed,
        ];
        for c in [
            OperatorCommand::TakeOff,
            OperatorCommand::Land,
            OperatorCommand::EmergencyLand,
            OperatorCommand::Kill,
            OperatorCommand::SwitchTask(Task::Waypoint),
            OperatorCommand::SwitchTask(Task::Consensus),
            OperatorCommand::Quit,
            OperatorCommand::Reset,
        ] {
            all.push(Event::Operator(c));
        }
        for f in [
            PreflightFailure::NotConnected(3),
            PreflightFailure::NotTracked(1),
            PreflightFailure::BatteryLow(2),
            PreflightFailure::RadioBudget,
            PreflightFailure::Timeout,
            PreflightFailure::FaultDuringPreflight,
            PreflightFailure::Locked(2),
        ] {
            all.push(Event::PreflightFailed(f));
        }
        for e in all {
            assert_eq!(decode_event(encode_event(&e)), Some(e));
        }
        assert_eq!(decode_event([42, 0, 0, 0, 0, 0]), None);
    }

    #[test]
    fn layout_is_pinned_and_round_trips() {
        let dir = std::env::temp_dir().join(format!("flockd-inputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("inputs.bin");
        let rec = TickInputsRecord {
            now: Instant::from_micros(5000),
            mocap: vec![UavMeasurement {
                pos_m: Vector3::new(0.1, -0.2, 0.7),
                vel_mps: Vector3::new(0.0, 1e-300, -0.0),
                yaw_rad: 0.25,
                valid: true,
            }],
            links: vec![LinkHealth {
                link_ok: true,
                battery_low: false,
            }],
            events: vec![Event::Operator(OperatorCommand::TakeOff)],
            leader: Leader::default(),
        };
        let mut w = InputsWriter::create(&p, 1).unwrap();
        w.write(&rec).unwrap();
        w.finish().unwrap();
        let bytes = std::fs::read(&p).unwrap();
        // header 22 + time 8 + leader 48 + one UAV 59 + count 1 + one event 6.
        assert_eq!(bytes.len(), 22 + 8 + 48 + 59 + 1 + 6);
        assert_eq!(&bytes[..14], MAGIC);
        let mut r = InputsReader::open(&p).unwrap();
        let mut back = rec.clone();
        back.events.clear();
        assert!(r.next_into(&mut back).unwrap());
        assert_eq!(back.mocap[0].vel_mps.z.to_bits(), (-0.0f64).to_bits());
        assert_eq!(back, rec);
        assert!(!r.next_into(&mut back).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
