//! The run summary (`summary.json`): per UAV RMS formation error, peak deviation and settling time
//! after the disturbance, final error — computed incrementally from the tick stream so a long live
//! run needs no second pass.
//!
//! Definitions (all on the horizontal slot error |x_i − Δ_i − x_0|, true positions in simulation,
//! measured ones live): `rms_consensus_m` over every consensus tick; `rms_after_push_m` over the
//! consensus ticks from the push start on; `peak_while_pushed_m` the largest error from the push
//! start to `PEAK_WINDOW_S` after it ends; `settling_time_s` the time from the push end until the
//! error last rises above `SETTLED_M` (`None` if it never settles); `final_error_m` the mean error
//! over the last second.

use serde::Serialize;

use crate::config::{Config, DisturbanceEffect};

/// Error under which a UAV counts as settled in its slot, m.
pub const SETTLED_M: f64 = 0.1;
/// How long after the push ends the peak is still looked for, s.
pub const PEAK_WINDOW_S: f64 = 5.0;

/// The disturbance window the summary is about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PushWindow {
    /// The pushed UAV (0-based).
    pub uav: usize,
    /// Push start, s.
    pub start_s: f64,
    /// Push end, s.
    pub end_s: f64,
}

/// Per-UAV results.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct UavSummary {
    /// Name.
    pub name: String,
    /// RMS slot error over the consensus phase, m.
    pub rms_consensus_m: f64,
    /// RMS slot error from the push start to the end of the run (consensus ticks), m.
    pub rms_after_push_m: Option<f64>,
    /// Peak slot error while the push acts (and up to 5 s after), m.
    pub peak_while_pushed_m: Option<f64>,
    /// Time from the push end until the error stays below 0.1 m, s.
    pub settling_time_s: Option<f64>,
    /// Mean slot error over the last second, m.
    pub final_error_m: f64,
}

#[derive(Debug, Clone, Default)]
struct Acc {
    sum2: f64,
    n: u64,
    sum2_after: f64,
    n_after: u64,
    peak: Option<f64>,
    last_unsettled_s: Option<f64>,
    recent: std::collections::VecDeque<(f64, f64)>,
}

/// Incremental summary builder.
#[derive(Debug, Clone)]
pub struct SummaryAcc {
    names: Vec<String>,
    push: Option<PushWindow>,
    accs: Vec<Acc>,
    last_t_s: f64,
    followers_sum2: f64,
    followers_n: u64,
}

impl SummaryAcc {
    /// A builder for these UAVs and push window.
    pub fn new(names: Vec<String>, push: Option<PushWindow>) -> Self {
        let accs = vec![Acc::default(); names.len()];
        SummaryAcc {
            names,
            push,
            accs,
            last_t_s: 0.0,
            followers_sum2: 0.0,
            followers_n: 0,
        }
    }

    /// Add one UAV's slot error at `t_s`; `consensus` tells whether the consensus law was active.
    pub fn add(&mut self, t_s: f64, uav: usize, err_m: f64, consensus: bool) {
        self.last_t_s = t_s;
        let Some(a) = self.accs.get_mut(uav) else {
            return;
        };
        if !err_m.is_finite() {
            return;
        }
        a.recent.push_back((t_s, err_m));
        while a.recent.front().is_some_and(|&(t, _)| t < t_s - 1.0) {
            a.recent.pop_front();
        }
        if consensus {
            a.sum2 += err_m * err_m;
            a.n += 1;
        }
        if let Some(p) = self.push {
            if t_s >= p.start_s {
                if consensus {
                    a.sum2_after += err_m * err_m;
                    a.n_after += 1;
                    if uav != p.uav {
                        self.followers_sum2 += err_m * err_m;
                        self.followers_n += 1;
                    }
                }
                if t_s <= p.end_s + PEAK_WINDOW_S {
                    a.peak = Some(a.peak.map_or(err_m, |pk: f64| pk.max(err_m)));
                }
                if t_s >= p.end_s && err_m > SETTLED_M {
                    a.last_unsettled_s = Some(t_s);
                }
            }
        }
    }

    /// RMS slot error of every UAV but the pushed one, over all of them and every consensus
    /// tick from the push start on: √(mean over ticks of Σ_followers |δ_i|² / n_followers), m.
    pub fn followers_rms_after_push_m(&self) -> Option<f64> {
        (self.followers_n > 0).then(|| (self.followers_sum2 / self.followers_n as f64).sqrt())
    }

    /// The per-UAV results.
    pub fn finish(&self) -> Vec<UavSummary> {
        self.names
            .iter()
            .zip(&self.accs)
            .map(|(name, a)| {
                let rms = |s: f64, n: u64| if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
                let fin = if a.recent.is_empty() {
                    0.0
                } else {
                    a.recent.iter().map(|&(_, e)| e).sum::<f64>() / a.recent.len() as f64
                };
                let settling = self.push.map(|p| match a.last_unsettled_s {
                    None => 0.0,
                    Some(t) => t - p.end_s,
                });
                // A UAV still unsettled at the end never settled.
                let settling = match (settling, a.last_unsettled_s) {
                    (Some(_), Some(t)) if (self.last_t_s - t) < 1e-9 => None,
                    (s, _) => s,
                };
                UavSummary {
                    name: name.clone(),
                    rms_consensus_m: rms(a.sum2, a.n),
                    rms_after_push_m: self.push.map(|_| rms(a.sum2_after, a.n_after)),
                    peak_while_pushed_m: a.peak,
                    settling_time_s: settling,
                    final_error_m: fin,
                }
            })
            .collect()
    }
}

/// The first scripted push of `c`'s scenario (what the summary reports on), in mission time.
pub fn push_window(c: &Config) -> Option<PushWindow> {
    c.scenario.as_ref().and_then(|s| {
        s.disturbances
            .iter()
            .find(|d| matches!(d.effect, DisturbanceEffect::Push { .. }))
            .map(|d| PushWindow {
                uav: d.uav,
                start_s: d.at.as_secs_f64(),
                end_s: (d.at + d.duration).as_secs_f64(),
            })
    })
}

/// The mocap counters a run reports (`summary.json` "mocap", live and simulated alike): the pose
/// quality stage's (frames, gaps, duplicates, out-of-order, restarts, rejections, conflicts),
/// per body (`bodies`), and, when the source is a real receiver, its own (datagrams, bad
/// sender, malformed, the stream-integrity conflicts and the frame assembly).
pub fn mocap_counters(
    q: &vicon::quality::QualityStats,
    rx: Option<&vicon::RxStats>,
    bodies: &[vicon::quality::BodyEstimate],
) -> serde_json::Value {
    let per_body: serde_json::Map<String, serde_json::Value> = bodies
        .iter()
        .map(|b| {
            let c = &b.counters;
            (
                b.name.as_str().to_owned(),
                serde_json::json!({
                    "accepted": c.accepted,
                    "missing": c.missing,
                    "rejected_speed": c.outlier_speed,
                    "rejected_volume": c.outlier_volume,
                    "occluded": c.occluded,
                    "conflicts": c.conflicts,
                    "frozen": c.frozen,
                }),
            )
        })
        .collect();
    let mut v = serde_json::json!({
        "frames_accepted": q.frames,
        "gaps": q.gaps,
        "duplicates": q.duplicates,
        "out_of_order": q.out_of_order,
        "restarts": q.restarts,
        "rejected_speed": q.outlier_speed,
        "rejected_volume": q.outlier_volume,
        "frozen": q.frozen,
        "occluded": q.occluded,
        "untracked": q.untracked,
        "conflicts": q.conflicts,
        "bodies": per_body,
    });
    if let (Some(rx), Some(m)) = (rx, v.as_object_mut()) {
        m.insert(
            "receiver".into(),
            serde_json::json!({
                "received": rx.received,
                "bytes": rx.bytes,
                "frames": rx.frames,
                "rejected": rx.rejected(),
                "bad_sender": rx.bad_sender,
                "malformed": rx.malformed,
                "truncated": rx.truncated,
                "oversize": rx.oversize,
                "too_many_bodies": rx.too_many_bodies,
                "bad_name": rx.bad_name,
                "non_finite": rx.non_finite,
                "io_errors": rx.io_errors,
                "partial": rx.partial,
                "items_skipped": rx.items_skipped,
                "conflicts": rx.integrity.conflicts(),
                "second_sender": rx.integrity.second_sender,
                "frame_number_conflicts": rx.integrity.frame_jumps,
                "body_conflicts": rx.integrity.body_conflicts,
                "late": rx.integrity.out_of_order,
                "probation": rx.integrity.probation,
                "stream_restarts": rx.integrity.restarts,
                "last_conflict": rx.integrity.last.map(|c| serde_json::json!({
                    "kind": c.kind.name(),
                    "from": c.from.to_string(),
                    "stream": c.stream.map(|s| s.to_string()),
                    "frame_no": c.frame_no,
                    "stream_frame_no": c.stream_frame_no,
                })),
                "frames_complete": rx.assembly.complete,
                "frames_incomplete": rx.assembly.incomplete,
                "late_parts": rx.assembly.late_parts,
            }),
        );
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_settling_and_rms() {
        let push = PushWindow {
            uav: 0,
            start_s: 1.0,
            end_s: 2.0,
        };
        let mut s = SummaryAcc::new(vec!["a".into()], Some(push));
        // Error 0.05 before, 0.5 during the push, decays below 0.1 at 3.0 s.
        for k in 0..500 {
            let t = k as f64 * 0.01;
            let e = if t < 1.0 {
                0.05
            } else if t < 2.0 {
                0.5
            } else if t < 3.0 {
                0.3
            } else {
                0.02
            };
            s.add(t, 0, e, true);
        }
        let r = &s.finish()[0];
        assert_eq!(r.peak_while_pushed_m, Some(0.5));
        let st = r.settling_time_s.unwrap();
        assert!((st - 0.99).abs() < 1e-6, "{st}");
        assert!((r.final_error_m - 0.02).abs() < 1e-12);
        assert!(r.rms_consensus_m > 0.05 && r.rms_consensus_m < 0.5);
    }
}
