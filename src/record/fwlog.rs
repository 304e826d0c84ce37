//! What the radio threads hand the recorder about `firmware_logging` blocks
//! (`crate::runtime::fwlog` builds and decodes them): samples, starts and refusals, and the
//! recorder's side — one CSV per robot and topic in `firmware_log/` (`t_s,fw_time_ms,<vars>`),
//! the `/firmware_log` channel of `run.mcap` and the live view, and `firmware_log_started` /
//! `firmware_log_refused` events.

use flocktime::Instant;
use radio::crtp::log::LogData;
use radio::crtp::FwStatus;

use crate::config::fwlog::LogBlockSpec;

/// Most values in one sample (26 one-byte variables fill a block).
pub const MAX_VALUES: usize = LogData::MAX_VALUES;

/// Why a block does not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockRefusal {
    /// Variable `var` (index in the topic's list) is not in the Crazyflie's log TOC.
    NotInToc {
        /// Index into the topic's `vars`.
        var: u8,
    },
    /// Its values take more bytes than a log packet carries.
    TooLarge {
        /// Bytes needed.
        bytes: u8,
    },
    /// The firmware refused to create (or start) it.
    Firmware {
        /// Its status.
        status: FwStatus,
        /// True when starting failed (else creating).
        starting: bool,
    },
    /// No reply after the service retries.
    NoReply,
    /// The connect services gave up before the log TOC was known.
    ServicesFailed,
}

/// One decoded sample of a block.
#[derive(Debug, Clone, Copy)]
pub struct FwLogSample {
    /// Robot index (config order).
    pub uav: u16,
    /// Topic index in the robot's `firmware_logging`.
    pub topic: u8,
    /// Host time it arrived.
    pub at: Instant,
    /// The Crazyflie's timestamp, ms since boot (24 bits).
    pub fw_time_ms: u32,
    /// How many of `values` are set (the topic's variables, in order).
    pub n: u8,
    /// The values.
    pub values: [f64; MAX_VALUES],
}

impl FwLogSample {
    /// The values that are set.
    pub fn values(&self) -> &[f64] {
        self.values.get(..usize::from(self.n)).unwrap_or(&[])
    }
}

/// What the radio thread tells the recorder.
// Samples are the common message: copied whole into the bounded channel, never boxed (a box per
// sample would allocate on the radio thread).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum FwLogMsg {
    /// A sample.
    Sample(FwLogSample),
    /// A block started on (re)connect.
    Started {
        /// Robot index.
        uav: u16,
        /// Topic index.
        topic: u8,
        /// When.
        at: Instant,
    },
    /// A block was refused.
    Refused {
        /// Robot index.
        uav: u16,
        /// Topic index.
        topic: u8,
        /// Why.
        why: BlockRefusal,
        /// When.
        at: Instant,
    },
}

/// `why` in words, for the topic `spec` of robot `robot`.
pub fn refusal_text(robot: &str, spec: &LogBlockSpec, why: BlockRefusal) -> String {
    let what = format!("{robot}: firmware_logging topic `{}`", spec.topic);
    match why {
        BlockRefusal::NotInToc { var } => {
            let name = spec.vars.get(usize::from(var)).map_or("?", String::as_str);
            format!("{what} not started: `{name}` is not in this Crazyflie's log TOC (check the name and that its firmware has it, e.g. with cfclient's log TOC tab)")
        }
        BlockRefusal::TooLarge { bytes } => format!(
            "{what} not started: its variables take {bytes} bytes, a log packet carries {}: split it into two topics",
            LogData::MAX_VALUES
        ),
        BlockRefusal::Firmware { status, starting } => format!(
            "{what} not started: the Crazyflie refused to {} it ({status:?}; too many blocks or variables in use?)",
            if starting { "start" } else { "create" }
        ),
        BlockRefusal::NoReply => format!("{what} not started: the Crazyflie did not answer"),
        BlockRefusal::ServicesFailed => format!(
            "{what} not started: the connect services gave up before its log TOC was known (see the log; they start again on the next reconnect)"
        ),
    }
}

/// The `firmware_log/` CSV files of a run and the JSON form of a sample.
#[derive(Debug)]
pub struct FwLogWriter {
    dir: std::path::PathBuf,
    /// Per robot (config order): name and topics.
    robots: Vec<(String, Vec<LogBlockSpec>)>,
    /// Per robot and topic: its file once the first sample came, and rows written.
    files: Vec<Vec<(Option<std::io::BufWriter<std::fs::File>>, u64)>>,
}

fn num(out: &mut String, v: f64) {
    use std::fmt::Write;
    // Integers as integers; floats (they come from the firmware's f32) in f32's shortest form.
    let _ = if v.fract() == 0.0 && v.abs() < 1e15 {
        write!(out, "{}", v as i64)
    } else {
        write!(out, "{}", v as f32)
    };
}

impl FwLogWriter {
    /// The writer for a run folder `run_dir` and these robots' topics. Nothing is created
    /// until a sample arrives.
    pub fn new(run_dir: &std::path::Path, robots: Vec<(String, Vec<LogBlockSpec>)>) -> Self {
        let files = robots
            .iter()
            .map(|(_, t)| t.iter().map(|_| (None, 0)).collect())
            .collect();
        FwLogWriter {
            dir: run_dir.join("firmware_log"),
            robots,
            files,
        }
    }

    /// True when no robot has a topic.
    pub fn is_empty(&self) -> bool {
        self.robots.iter().all(|(_, t)| t.is_empty())
    }

    /// Robot `uav`'s name and its topic `topic`.
    pub fn topic(&self, uav: u16, topic: u8) -> Option<(&str, &LogBlockSpec)> {
        let (name, topics) = self.robots.get(usize::from(uav))?;
        Some((name.as_str(), topics.get(usize::from(topic))?))
    }

    /// Append `s` (at run time `t_s`) to its CSV file.
    pub fn sample(&mut self, t_s: f64, s: &FwLogSample) -> Result<(), super::RecordError> {
        use std::io::Write;
        let Some((name, spec)) = self.topic(s.uav, s.topic) else {
            return Ok(());
        };
        // Opened (and its header written) on the first sample only.
        let opened = self
            .files
            .get(usize::from(s.uav))
            .and_then(|f| f.get(usize::from(s.topic)))
            .is_some_and(|(f, _)| f.is_some());
        let new_file = if opened {
            None
        } else {
            let path = self.dir.join(format!("{name}.{}.csv", spec.topic));
            std::fs::create_dir_all(&self.dir).map_err(|e| super::RecordError::io(&self.dir, e))?;
            let f = std::fs::File::create(&path).map_err(|e| super::RecordError::io(&path, e))?;
            let mut w = std::io::BufWriter::new(f);
            let header = std::iter::once("t_s,fw_time_ms")
                .chain(spec.vars.iter().map(String::as_str))
                .collect::<Vec<_>>()
                .join(",");
            writeln!(w, "{header}").map_err(|e| super::RecordError::io(&path, e))?;
            Some(w)
        };
        let Some((file, rows)) = self
            .files
            .get_mut(usize::from(s.uav))
            .and_then(|f| f.get_mut(usize::from(s.topic)))
        else {
            return Ok(());
        };
        if let Some(w) = new_file {
            *file = Some(w);
        }
        let mut line = format!("{t_s:.6},{}", s.fw_time_ms);
        for v in s.values() {
            line.push(',');
            num(&mut line, *v);
        }
        if let Some(w) = file.as_mut() {
            writeln!(w, "{line}").map_err(|e| super::RecordError::io(&self.dir, e))?;
        }
        *rows += 1;
        Ok(())
    }

    /// `s` as the `/firmware_log` message: `{t_s, uav, topic, fw_time_ms, values: {group:
    /// {name: value}}}` (nested, so Foxglove paths read `values.stateEstimate.z`).
    pub fn json(&self, t_s: f64, s: &FwLogSample) -> Option<serde_json::Value> {
        let (name, spec) = self.topic(s.uav, s.topic)?;
        let mut values = serde_json::Map::new();
        for (var, v) in spec.vars.iter().zip(s.values()) {
            let (g, n) = var.split_once('.').unwrap_or(("", var));
            let group = values
                .entry(g.to_owned())
                .or_insert_with(|| serde_json::Value::Object(serde_json::Map::new()));
            if let serde_json::Value::Object(m) = group {
                m.insert(n.to_owned(), serde_json::json!(v));
            }
        }
        Some(serde_json::json!({
            "t_s": (t_s * 1e6).round() / 1e6, "uav": name, "topic": spec.topic, "fw_time_ms": s.fw_time_ms,
            "values": values,
        }))
    }

    /// Rows written per robot and topic: `{robot: {topic: rows}}` (for the summary).
    pub fn rows(&self) -> serde_json::Value {
        let mut out = serde_json::Map::new();
        for ((name, topics), files) in self.robots.iter().zip(&self.files) {
            if topics.is_empty() {
                continue;
            }
            let m: serde_json::Map<String, serde_json::Value> = topics
                .iter()
                .zip(files)
                .map(|(t, (_, rows))| (t.topic.clone(), serde_json::json!(rows)))
                .collect();
            out.insert(name.clone(), serde_json::Value::Object(m));
        }
        serde_json::Value::Object(out)
    }

    /// Flush every file.
    pub fn flush(&mut self) -> Result<(), super::RecordError> {
        use std::io::Write;
        for w in self
            .files
            .iter_mut()
            .flatten()
            .filter_map(|(f, _)| f.as_mut())
        {
            w.flush()
                .map_err(|e| super::RecordError::io(&self.dir, e))?;
        }
        Ok(())
    }
}
