//! `flockd replay RUN_DIR`: feed a run folder's recorded inputs (`inputs.bin`) through the
//! controller and mission stages again, built from the run's own `config.yaml`, and compare every
//! output with what was recorded in `ticks.csv` and `trust.csv` — bit for bit (the CSV floats are
//! shortest round-trip, so equal bits print equal).

use std::io::{BufRead, BufReader};
use std::path::Path;

use crate::config::Config;
use crate::control::tick::{Tick, TickInputs};
use crate::ground::{stages, TickInputsRecord};
use crate::record::inputs::InputsReader;

/// The outcome of a replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Ticks replayed.
    pub ticks: u64,
    /// `ticks.csv` rows compared.
    pub rows: u64,
    /// `trust.csv` rows compared.
    pub trust_rows: u64,
    /// Values that differ.
    pub mismatches: u64,
    /// The first difference, if any.
    pub first_mismatch: Option<String>,
}

impl ReplayReport {
    /// True when every output matched exactly.
    pub fn exact(&self) -> bool {
        self.mismatches == 0 && self.rows > 0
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
    /// The stages could not be built.
    #[error("{0}")]
    Ground(#[from] crate::ground::GroundError),
    /// The controller refused its parameters.
    #[error("{0}")]
    Params(#[from] crate::control::ParamError),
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
    let s = stages(&cfg)?;
    let mut tick = Tick::new(&s.graph, s.tick)?;
    let mut reader = InputsReader::open(&dir.join("inputs.bin"))?;
    let mut ticks_csv = lines(&dir.join("ticks.csv"))?;
    let mut trust_csv = lines(&dir.join("trust.csv"))?;
    let mut rec = TickInputsRecord {
        now: flocktime::Instant::ZERO,
        mocap: Vec::new(),
        links: Vec::new(),
        events: Vec::new(),
        leader: s.leader,
    };
    let mut state = None;
    let mut report = ReplayReport {
        ticks: 0,
        rows: 0,
        trust_rows: 0,
        mismatches: 0,
        first_mismatch: None,
    };
    let note = |report: &mut ReplayReport, what: String| {
        report.mismatches += 1;
        if report.first_mismatch.is_none() {
            report.first_mismatch = Some(what);
        }
    };
    while reader.next_into(&mut rec)? {
        let st = state.get_or_insert_with(|| tick.new_state(rec.now));
        let out = tick.step(
            rec.now,
            &TickInputs {
                mocap: &rec.mocap,
                links: &rec.links,
                events: &rec.events,
                leader: rec.leader,
            },
            st,
        );
        report.ticks += 1;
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
                    None => got == out.record.state.name(),
                    Some(v) => got.parse::<f64>().is_ok_and(|g| g.to_bits() == v.to_bits()),
                };
                if !ok {
                    let msg = format!(
                        "tick {} uav {i} {name}: recorded {got}, replayed {}",
                        report.ticks,
                        val.map_or(out.record.state.name().to_owned(), |v| v.to_string())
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
