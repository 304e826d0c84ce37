//! The per-tick CSV files of a run folder (`ticks.csv`, `trust.csv`) and the event log
//! (`events.jsonl`). Floats are written in Rust's shortest round-trip form, so equal runs give
//! byte-identical files and every value reads back exactly.

use super::RecordError;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Header of `ticks.csv`; pinned by a test — change it only together with README.md.
pub const TICKS_HEADER: &str = "t_s,uav,state,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,\
true_x_m,true_y_m,true_z_m,ex_m,ey_m,rx_mps,ry_mps,ux_mps2,uy_mps2,\
roll_deg,pitch_deg,yawrate_dps,thrust_pwm,link_quality";

/// Header of `trust.csv`; pinned by a test.
pub const TRUST_HEADER: &str = "t_s,i,j,tau,d";

/// One row of `ticks.csv`: one UAV at one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickRow<'a> {
    /// Tick time, s since the run started.
    pub t_s: f64,
    /// UAV index (0-based, config order).
    pub uav: usize,
    /// Mission state name.
    pub state: &'a str,
    /// Measured/estimated position the controller used, m.
    pub pos_m: [f64; 3],
    /// Measured/estimated velocity the controller used, m/s.
    pub vel_mps: [f64; 3],
    /// True position (simulation only; `None` when live), m.
    pub true_pos_m: Option<[f64; 3]>,
    /// Neighbourhood error e_i (x, y), m.
    pub e_m: [f64; 2],
    /// Sliding variable r_i (x, y), m/s.
    pub r_mps: [f64; 2],
    /// Control u_i (x, y), m/s².
    pub u_mps2: [f64; 2],
    /// Roll as sent, deg.
    pub roll_deg: f64,
    /// Pitch as sent, deg.
    pub pitch_deg: f64,
    /// Yaw rate as sent, deg/s.
    pub yawrate_dps: f64,
    /// Thrust as sent, PWM.
    pub thrust_pwm: f64,
    /// Link quality in [0, 1].
    pub link_quality: f64,
}

/// One row of `trust.csv`: UAV i's trust in neighbour j at one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrustRow {
    /// Tick time, s.
    pub t_s: f64,
    /// The UAV that trusts (row of the adjacency), 0-based.
    pub i: usize,
    /// The neighbour it listens to, 0-based.
    pub j: usize,
    /// Instantaneous trust τ_ij (59).
    pub tau: f64,
    /// Filtered edge-weight factor d_ij (60).
    pub d: f64,
}

struct LineFile {
    path: PathBuf,
    out: BufWriter<File>,
    line: String,
}

impl LineFile {
    fn create(path: &Path, header: Option<&str>) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|e| RecordError::io(path, e))?;
        let mut f = LineFile {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, file),
            line: String::with_capacity(512),
        };
        if let Some(h) = header {
            f.line.push_str(h);
            f.flush_line()?;
        }
        Ok(f)
    }

    fn flush_line(&mut self) -> Result<(), RecordError> {
        self.line.push('\n');
        let r = self.out.write_all(self.line.as_bytes());
        self.line.clear();
        r.map_err(|e| RecordError::io(&self.path, e))
    }

    fn finish(mut self) -> Result<(), RecordError> {
        self.out.flush().map_err(|e| RecordError::io(&self.path, e))
    }
}

fn push_f(line: &mut String, v: f64) {
    // `{}` on f64 is the shortest representation that reads back to the same bits.
    let _ = write!(line, ",{v}");
}

/// Writer for `ticks.csv` (buffered: a crash loses at most the last 64 KiB of rows).
pub struct TicksWriter {
    f: LineFile,
}

impl TicksWriter {
    /// Create `path` and write the header.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        Ok(TicksWriter {
            f: LineFile::create(path, Some(TICKS_HEADER))?,
        })
    }

    /// Append one row.
    pub fn write(&mut self, r: &TickRow<'_>) -> Result<(), RecordError> {
        let l = &mut self.f.line;
        let _ = write!(l, "{},{},{}", r.t_s, r.uav, r.state);
        for v in r.pos_m.iter().chain(r.vel_mps.iter()) {
            push_f(l, *v);
        }
        match r.true_pos_m {
            Some(p) => p.iter().for_each(|v| push_f(l, *v)),
            None => l.push_str(",,,"),
        }
        for v in r.e_m.iter().chain(r.r_mps.iter()).chain(r.u_mps2.iter()) {
            push_f(l, *v);
        }
        for v in [
            r.roll_deg,
            r.pitch_deg,
            r.yawrate_dps,
            r.thrust_pwm,
            r.link_quality,
        ] {
            push_f(l, v);
        }
        self.f.flush_line()
    }

    /// Flush and close.
    pub fn finish(self) -> Result<(), RecordError> {
        self.f.finish()
    }
}

/// Writer for `trust.csv`.
pub struct TrustWriter {
    f: LineFile,
}

impl TrustWriter {
    /// Create `path` and write the header.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        Ok(TrustWriter {
            f: LineFile::create(path, Some(TRUST_HEADER))?,
        })
    }

    /// Append one row.
    pub fn write(&mut self, r: &TrustRow) -> Result<(), RecordError> {
        let _ = write!(self.f.line, "{},{},{},{},{}", r.t_s, r.i, r.j, r.tau, r.d);
        self.f.flush_line()
    }

    /// Flush and close.
    pub fn finish(self) -> Result<(), RecordError> {
        self.f.finish()
    }
}

/// Writer for `events.jsonl`: one JSON object per line, `{"t_s":…,"kind":…,…}`, each line
/// flushed to the file as it is written.
pub struct EventsWriter {
    f: LineFile,
}

impl EventsWriter {
    /// Create `path`.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        Ok(EventsWriter {
            f: LineFile::create(path, None)?,
        })
    }

    /// Append one event: its time, a kind, and extra fields (a JSON object, merged in).
    pub fn write(
        &mut self,
        t_s: f64,
        kind: &str,
        fields: serde_json::Value,
    ) -> Result<(), RecordError> {
        let mut obj = serde_json::Map::new();
        // Microseconds are the clock's resolution: 3.006177, not 3.0061769999999997.
        obj.insert("t_s".into(), serde_json::json!((t_s * 1e6).round() / 1e6));
        obj.insert("kind".into(), serde_json::json!(kind));
        if let serde_json::Value::Object(m) = fields {
            obj.extend(m);
        }
        let text = serde_json::Value::Object(obj).to_string();
        self.f.line.push_str(&text);
        self.f.flush_line()?;
        // Written through: a crash (SIGKILL, power loss of the ground station) keeps every event
        // up to the last one. Events are rare (state changes, failsafes), so this costs nothing
        // on the tick path.
        self.f
            .out
            .flush()
            .map_err(|e| RecordError::io(&self.f.path, e))
    }

    /// Flush and close.
    pub fn finish(self) -> Result<(), RecordError> {
        self.f.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_are_on_disk_before_the_writer_is_finished() {
        let dir = std::env::temp_dir().join(format!("flockd-events-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("events.jsonl");
        let mut w = EventsWriter::create(&p).unwrap();
        w.write(1.5, "state", serde_json::json!({"to": "taking_off"}))
            .unwrap();
        // No finish, no drop: what a SIGKILL leaves.
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text,
            "{\"kind\":\"state\",\"t_s\":1.5,\"to\":\"taking_off\"}\n"
        );
        std::mem::forget(w);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn headers_are_pinned() {
        // Changing these breaks every analysis script; update README.md "Record format" too.
        assert_eq!(
            TICKS_HEADER,
            "t_s,uav,state,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,true_x_m,true_y_m,true_z_m,\
ex_m,ey_m,rx_mps,ry_mps,ux_mps2,uy_mps2,roll_deg,pitch_deg,yawrate_dps,thrust_pwm,link_quality"
        );
        assert_eq!(TRUST_HEADER, "t_s,i,j,tau,d");
        assert_eq!(TICKS_HEADER.split(',').count(), 23);
    }

    #[test]
    fn rows_round_trip_exactly_and_live_rows_leave_truth_empty() {
        let dir = std::env::temp_dir().join(format!("flockd-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("ticks.csv");
        let mut w = TicksWriter::create(&p).unwrap();
        let row = TickRow {
            t_s: 0.005,
            uav: 2,
            state: "Consensus",
            pos_m: [0.1, -0.2, 0.7000000000000001],
            true_pos_m: Some([1.0 / 3.0, 0.0, 0.7]),
            thrust_pwm: 40_000.0,
            link_quality: 1.0,
            ..Default::default()
        };
        w.write(&row).unwrap();
        w.write(&TickRow {
            true_pos_m: None,
            ..row
        })
        .unwrap();
        w.finish().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], TICKS_HEADER);
        let f: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(f.len(), 23);
        assert_eq!(f[5].parse::<f64>().unwrap(), 0.7000000000000001);
        assert_eq!(f[9].parse::<f64>().unwrap(), 1.0 / 3.0);
        let g: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(&g[9..12], &["", "", ""]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
