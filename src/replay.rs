//! `flockd replay RUN_DIR`: feed a run folder's recorded inputs (`inputs.bin`: the control core's
//! inputs, tick by tick) through a control core built as the run built it (its `config.yaml` and
//! the setup in `inputs.bin`), and compare every output with the recording: the tick records in
//! `ticks.csv` and `trust.csv` bit for bit (the CSV floats are shortest round-trip, so equal bits
//! print equal) and the radio batches in `uplink.bin` byte for byte.

use std::io::{BufRead, BufReader};
use std::path::Path;

use flockd_core::station::StationInputs;

use crate::config::Config;
use crate::record::inputs::InputsReader;
use crate::runtime::build_core;

/// The outcome of a replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Ticks replayed.
    pub ticks: u64,
    /// `ticks.csv` rows compared.
    pub rows: u64,
    /// `trust.csv` rows compared.
    pub trust_rows: u64,
    /// Ticks whose radio batches were compared with `uplink.bin` (0 without it).
    pub batches: u64,
    /// Ticks whose mocap frames were not all recorded (cannot be exact).
    pub incomplete_ticks: u64,
    /// Values that differ.
    pub mismatches: u64,
    /// The first difference, if any.
    pub first_mismatch: Option<String>,
}

impl ReplayReport {
    /// True when every output matched exactly.
    pub fn exact(&self) -> bool {
        self.mismatches == 0 && self.rows > 0 && self.incomplete_ticks == 0
    }
}

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A file of the run folder is missing or unreadable.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The recorded config no longer loads.
    #[error("config.yaml: {0}")]
    Config(#[from] crate::config::ConfigError),
    /// The control core could not be built as the run built it.
    #[error("{0}")]
    Core(#[from] crate::runtime::RuntimeError),
    /// `inputs.bin` is unreadable.
    #[error("inputs.bin: {0}")]
    Inputs(#[from] crate::record::inputs::InputsError),
    /// The recorded files disagree with each other (row counts).
    #[error("{0}")]
    Shape(String),
}

fn lines(path: &Path) -> Result<std::io::Lines<BufReader<std::fs::File>>, ReplayError> {
    let f = std::fs::File::open(path).map_err(|e| ReplayError::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    let mut l = BufReader::new(f).lines();
    let _header = l.next();
    Ok(l)
}

/// Replay the run folder `dir`.
pub fn replay(dir: &Path) -> Result<ReplayReport, ReplayError> {
    let cfg = Config::load(dir.join("config.yaml"))?;
    let mut reader = InputsReader::open(dir)?;
    let mut core = build_core(&cfg, reader.setup())?;
    let n = reader.setup().station.names.len();
    let mut ticks_csv = lines(&dir.join("ticks.csv"))?;
    let mut trust_csv = lines(&dir.join("trust.csv"))?;
    let mut rec = StationInputs::with_uavs(n);
    let mut recorded_uplink = Vec::new();
    let mut uplink = Vec::new();
    let mut frames = Vec::new();
    let mut report = ReplayReport {
        ticks: 0,
        rows: 0,
        trust_rows: 0,
        batches: 0,
        incomplete_ticks: 0,
        mismatches: 0,
        first_mismatch: None,
    };
    let note = |report: &mut ReplayReport, what: String| {
        report.mismatches += 1;
        if report.first_mismatch.is_none() {
            report.first_mismatch = Some(what);
        }
    };
    while reader.next_into(&mut rec, &mut recorded_uplink)? {
        report.incomplete_ticks += u64::from(rec.frames_not_recorded > 0);
        rec.frames_into(&mut frames);
        for f in &frames {
            core.on_mocap_frame(f);
        }
        let state = core.tick(rec.now, &rec.tick_in()).state;
        report.ticks += 1;
        if reader.has_uplink() {
            uplink.clear();
            for b in core.uplink().batches() {
                b.encode_into(&mut uplink);
            }
            report.batches += 1;
            if uplink != recorded_uplink {
                let at = uplink
                    .iter()
                    .zip(&recorded_uplink)
                    .position(|(a, b)| a != b)
                    .unwrap_or(uplink.len().min(recorded_uplink.len()));
                let msg = format!(
                    "tick {} radio batches: replayed bytes differ from uplink.bin at byte {at}",
                    report.ticks
                );
                note(&mut report, msg);
            }
        }
        let out = core.ground().last_output();
        for (i, u) in out.record.uavs.iter().enumerate() {
            let line = ticks_csv
                .next()
                .ok_or_else(|| {
                    ReplayError::Shape(format!("ticks.csv ends before tick {}", report.ticks))
                })?
                .map_err(|e| ReplayError::Io {
                    path: "ticks.csv".into(),
                    source: e,
                })?;
            report.rows += 1;
            let f: Vec<&str> = line.split(',').collect();
            let expect = [
                ("state", 2, None),
                ("x_m", 3, Some(u.pos_m.x)),
                ("y_m", 4, Some(u.pos_m.y)),
                ("z_m", 5, Some(u.pos_m.z)),
                ("vx_mps", 6, Some(u.vel_mps.x)),
                ("vy_mps", 7, Some(u.vel_mps.y)),
                ("vz_mps", 8, Some(u.vel_mps.z)),
                ("ex_m", 12, Some(u.e_m.x)),
                ("ey_m", 13, Some(u.e_m.y)),
                ("rx_mps", 14, Some(u.r_mps.x)),
                ("ry_mps", 15, Some(u.r_mps.y)),
                ("ux_mps2", 16, Some(u.u_mps2.x)),
                ("uy_mps2", 17, Some(u.u_mps2.y)),
                ("roll_deg", 18, Some(u.cmd.roll_deg)),
                ("pitch_deg", 19, Some(u.cmd.pitch_deg)),
                ("yawrate_dps", 20, Some(u.cmd.yaw_rate_dps)),
                ("thrust_pwm", 21, Some(f64::from(u.cmd.thrust_pwm))),
            ];
            for (name, col, val) in expect {
                let got = f.get(col).copied().unwrap_or("");
                let ok = match val {
                    None => got == state.name(),
                    Some(v) => got.parse::<f64>().is_ok_and(|g| g.to_bits() == v.to_bits()),
                };
                if !ok {
                    let msg = format!(
                        "tick {} uav {i} {name}: recorded {got}, replayed {}",
                        report.ticks,
                        val.map_or(state.name().to_owned(), |v| v.to_string())
                    );
                    note(&mut report, msg);
                }
            }
        }
        for (k, d) in out.record.edge_d.iter().enumerate() {
            let line = trust_csv
                .next()
                .ok_or_else(|| {
                    ReplayError::Shape(format!("trust.csv ends before tick {}", report.ticks))
                })?
                .map_err(|e| ReplayError::Io {
                    path: "trust.csv".into(),
                    source: e,
                })?;
            report.trust_rows += 1;
            let got = line.rsplit(',').next().unwrap_or("");
            if !got.parse::<f64>().is_ok_and(|g| g.to_bits() == d.to_bits()) {
                let msg = format!(
                    "tick {} edge {k} d: recorded {got}, replayed {d}",
                    report.ticks
                );
                note(&mut report, msg);
            }
        }
    }
    if ticks_csv.next().is_some() {
        return Err(ReplayError::Shape(
            "ticks.csv has more rows than inputs.bin has ticks".into(),
        ));
    }
    Ok(report)
}
