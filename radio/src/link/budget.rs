//! The radio budget: packets per second a configuration needs (UAVs × setpoint rate, pose
//! packets, extra polling) against what each dongle kind and protocol carries, as busy USB time
//! per second from the emulated dongle's timing model (`dongle::TimingModel`). Pure function.
//!
//! Cost per item, µs of dongle time (CR2: 2.5 ms control, 0.35 + 0.35 ms bulk OUT+IN; PA: 1 ms
//! control, 1 + 1 ms bulk; protocol notes §7.4):
//! - acked unicast: CR2 inline 700; CR2 legacy 700 (+2500 address switch when > 1 UAV on the
//!   dongle); PA 2000 (+1000 address switch when > 1 UAV).
//! - broadcast packet: CR2 inline 700 (one packet per transfer, reply read); CR2 legacy and PA
//!   99.55: one OUT (350 / 1000) carries two packets. PA 0.53 cannot broadcast at all (protocol
//!   notes §0.1): its poses go unicast, one acked packet per UAV per pose tick, whatever the
//!   requested pose mode, and the report says so.
//! - legacy mode mixing broadcast and unicast: 4 control transfers per tick (ack off, broadcast
//!   address, ack on, unicast address).
//!
//! Resulting capacities (acked packets/s, one UAV, no broadcasts): CR2 inline ≈ 1430, PA ≈ 500;
//! with several UAVs per dongle: CR2 legacy ≈ 310, PA ≈ 333.

use crate::dongle::TimingModel;

/// A dongle and the protocol it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DongleProtocol {
    /// Crazyradio PA 0.53 (any PA before 99.55): legacy, no broadcasts.
    PaRelease,
    /// Crazyradio PA 99.55: legacy, two no-ack packets per OUT.
    PaMaster,
    /// Crazyradio 2.0 with inline mode off (firmware 1.x, 5.0, or inline not used).
    Cr2Legacy,
    /// Crazyradio 2.0 ≥ 5.1 in inline mode.
    Cr2Inline,
}

impl std::fmt::Display for DongleProtocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DongleProtocol::PaRelease => "Crazyradio PA (firmware 0.53)",
            DongleProtocol::PaMaster => "Crazyradio PA (firmware 99.55)",
            DongleProtocol::Cr2Legacy => "Crazyradio 2.0 (legacy mode)",
            DongleProtocol::Cr2Inline => "Crazyradio 2.0 (inline mode)",
        })
    }
}

impl DongleProtocol {
    /// Whether the dongle can send no-ack broadcasts (every one but a PA before 99.55).
    pub const fn can_broadcast(self) -> bool {
        !matches!(self, DongleProtocol::PaRelease)
    }

    /// The pose mode the dongle really carries: a packed broadcast mode becomes unicast on a
    /// dongle that cannot broadcast.
    pub const fn effective_pose_mode(self, wanted: PoseMode) -> PoseMode {
        match wanted {
            PoseMode::PackedPose | PoseMode::PackedPosition if !self.can_broadcast() => {
                PoseMode::Unicast
            }
            m => m,
        }
    }
}

/// How poses reach the Crazyflies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PoseMode {
    /// No pose streaming.
    None,
    /// Packed poses, 2 per broadcast packet (port 6 ch 1 type 9).
    PackedPose,
    /// Packed positions, 4 per broadcast packet (port 6 ch 2).
    PackedPosition,
    /// One acked ext-pose packet per UAV.
    Unicast,
}

/// What a configuration asks of the radios.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BudgetInput<'a> {
    /// The dongles; UAVs are spread over them as evenly as possible.
    pub dongles: &'a [DongleProtocol],
    /// Number of UAVs.
    pub uavs: usize,
    /// Setpoints per second per UAV (one acked packet each).
    pub setpoint_rate_hz: f64,
    /// Pose updates per second (mocap rate).
    pub pose_rate_hz: f64,
    /// Pose streaming.
    pub pose_mode: PoseMode,
    /// Times each no-ack broadcast is sent (≥ 1).
    pub broadcast_repeats: u8,
    /// Downlink polls per second per UAV wanted; acked setpoints count as polls, so only the
    /// excess over `setpoint_rate_hz` costs packets.
    pub poll_rate_hz: f64,
    /// Highest busy fraction allowed per dongle (headroom for retries), e.g. 0.8.
    pub max_utilisation: f64,
    /// When set, an advised setpoint rate is one the config accepts: a divisor of this (the
    /// control rate) that also divides 1 kHz.
    pub rate_base_hz: Option<u32>,
}

/// One dongle's load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DongleLoad {
    /// The dongle.
    pub protocol: DongleProtocol,
    /// UAVs assigned.
    pub uavs: usize,
    /// How its poses go out (unicast on a dongle that cannot broadcast).
    pub pose_mode: PoseMode,
    /// Radio packets per second it must carry.
    pub packets_per_s: f64,
    /// Busy fraction of its USB time (1.0 = saturated).
    pub utilisation: f64,
}

/// The verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetReport {
    /// Per-dongle load.
    pub loads: Vec<DongleLoad>,
    /// The allowed busy fraction.
    pub max_utilisation: f64,
    /// What to change, or why it fits.
    pub message: String,
}

impl BudgetReport {
    /// True when every dongle stays under the allowed utilisation.
    pub fn fits(&self) -> bool {
        !self.loads.is_empty()
            && self
                .loads
                .iter()
                .all(|l| l.utilisation <= self.max_utilisation)
    }

    /// Highest utilisation of any dongle.
    pub fn worst(&self) -> f64 {
        self.loads.iter().map(|l| l.utilisation).fold(0.0, f64::max)
    }
}

fn us(x: u64) -> f64 {
    x as f64
}

/// Busy µs per second and packets per second of one dongle carrying `n` UAVs.
fn load(p: DongleProtocol, n: usize, i: &BudgetInput<'_>) -> (f64, f64) {
    if n == 0 {
        return (0.0, 0.0);
    }
    let cr2 = TimingModel::CRAZYRADIO2;
    let pa = TimingModel::CRAZYRADIO_PA;
    let t = if matches!(p, DongleProtocol::Cr2Legacy | DongleProtocol::Cr2Inline) {
        cr2
    } else {
        pa
    };
    let pair = us(t.bulk_out_us + t.bulk_in_us);
    let switch = if n > 1 && p != DongleProtocol::Cr2Inline {
        us(t.control_us)
    } else {
        0.0
    };
    let unicast_us = pair + switch;
    let nf = n as f64;
    let reps = f64::from(i.broadcast_repeats.max(1));
    let polls = (i.poll_rate_hz - i.setpoint_rate_hz).max(0.0);
    let mut unicast = nf * (i.setpoint_rate_hz.max(0.0) + polls);
    let per_packet = |k: usize| nf.div_euclid(k as f64) + if n % k == 0 { 0.0 } else { 1.0 };
    let bcast = match p.effective_pose_mode(i.pose_mode) {
        PoseMode::None => 0.0,
        PoseMode::PackedPose => per_packet(2) * reps * i.pose_rate_hz,
        PoseMode::PackedPosition => per_packet(4) * reps * i.pose_rate_hz,
        PoseMode::Unicast => {
            unicast += nf * i.pose_rate_hz;
            0.0
        }
    };
    let bcast_us = match p {
        DongleProtocol::Cr2Inline => pair,
        DongleProtocol::Cr2Legacy | DongleProtocol::PaMaster => us(t.bulk_out_us) / 2.0,
        DongleProtocol::PaRelease => 0.0, // never broadcasts (bcast is 0 here)
    };
    let mode_switch = if bcast > 0.0 && unicast > 0.0 && p != DongleProtocol::Cr2Inline {
        4.0 * us(t.control_us) * i.pose_rate_hz
    } else {
        0.0
    };
    (
        unicast * unicast_us + bcast * bcast_us + mode_switch,
        unicast + bcast,
    )
}

fn spread(uavs: usize, dongles: usize, k: usize) -> usize {
    uavs / dongles + usize::from(k < uavs % dongles)
}

fn evaluate_loads(i: &BudgetInput<'_>) -> Vec<DongleLoad> {
    let d = i.dongles.len();
    i.dongles
        .iter()
        .enumerate()
        .map(|(k, &protocol)| {
            let uavs = spread(i.uavs, d, k);
            let (busy_us, packets_per_s) = load(protocol, uavs, i);
            DongleLoad {
                protocol,
                uavs,
                pose_mode: protocol.effective_pose_mode(i.pose_mode),
                packets_per_s,
                utilisation: busy_us / 1e6,
            }
        })
        .collect()
}

fn fits(i: &BudgetInput<'_>) -> bool {
    let loads = evaluate_loads(i);
    !loads.is_empty() && loads.iter().all(|l| l.utilisation <= i.max_utilisation)
}

/// Evaluate a configuration. The message names what to change when it does not fit: how many
/// dongles of the same kind would do, whether Crazyradio 2.0 inline mode would, and the highest
/// setpoint rate that fits the current dongles.
pub fn evaluate(i: &BudgetInput<'_>) -> BudgetReport {
    let loads = evaluate_loads(i);
    let mut report = BudgetReport {
        loads,
        max_utilisation: i.max_utilisation,
        message: String::new(),
    };
    if i.dongles.is_empty() {
        report.message = "no dongle configured: add at least one Crazyradio".into();
        return report;
    }
    let forced_unicast = i.pose_mode != PoseMode::None
        && i.pose_mode != PoseMode::Unicast
        && i.dongles.iter().any(|d| !d.can_broadcast());
    let poses_note = if forced_unicast {
        format!(
            "; poses unicast, {:.0} acked packets/s per UAV (a Crazyradio PA before firmware 99.55 cannot broadcast)",
            i.pose_rate_hz
        )
    } else {
        String::new()
    };
    if report.fits() {
        report.message = format!(
            "radio budget fits: {} UAVs on {} dongle(s), worst dongle {:.0}% busy (limit {:.0}%){poses_note}",
            i.uavs,
            i.dongles.len(),
            report.worst() * 100.0,
            i.max_utilisation * 100.0
        );
        return report;
    }
    let kind = i
        .dongles
        .first()
        .copied()
        .unwrap_or(DongleProtocol::Cr2Inline);
    let mut advice = Vec::new();
    let need = (1..=64).find(|&k| {
        let ds = vec![kind; k];
        fits(&BudgetInput { dongles: &ds, ..*i })
    });
    match need {
        Some(k) => advice.push(format!("use {k} × {kind}")),
        None => advice.push(format!("no number of {kind} carries this")),
    }
    if forced_unicast && kind == DongleProtocol::PaRelease {
        let master = (1..=64).find(|&k| {
            let ds = vec![DongleProtocol::PaMaster; k];
            fits(&BudgetInput { dongles: &ds, ..*i })
        });
        if let Some(k) = master {
            advice.push(format!(
                "or {k} × Crazyradio PA on firmware 99.55 (broadcast poses)"
            ));
        }
    }
    if kind != DongleProtocol::Cr2Inline {
        let inline = (1..=64).find(|&k| {
            let ds = vec![DongleProtocol::Cr2Inline; k];
            fits(&BudgetInput { dongles: &ds, ..*i })
        });
        if let Some(k) = inline {
            advice.push(format!(
                "or {k} × Crazyradio 2.0 in inline mode (firmware ≥ 5.1)"
            ));
        }
    }
    let mut lo = 0.0;
    let mut hi = i.setpoint_rate_hz;
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if fits(&BudgetInput {
            setpoint_rate_hz: mid,
            ..*i
        }) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let advised = match i.rate_base_hz {
        // The largest accepted rate that fits.
        Some(base) => (1..=base)
            .rev()
            .filter(|r| base % r == 0 && 1000 % r == 0 && f64::from(*r) < i.setpoint_rate_hz)
            .find(|r| {
                fits(&BudgetInput {
                    setpoint_rate_hz: f64::from(*r),
                    ..*i
                })
            })
            .map(f64::from),
        None => (lo >= 1.0).then(|| lo.floor()),
    };
    if let Some(r) = advised {
        advice.push(format!("or lower the setpoint rate to {r:.0} Hz"));
    }
    if i.pose_mode == PoseMode::Unicast {
        advice.push("or stream poses as packed broadcasts".into());
    }
    report.message = format!(
        "radio budget exceeded: {} UAVs at {} Hz need {:.0}% of the busiest dongle's time (limit {:.0}%){poses_note}; {}",
        i.uavs,
        i.setpoint_rate_hz,
        report.worst() * 100.0,
        i.max_utilisation * 100.0,
        advice.join(", ")
    );
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn swarm(dongles: &[DongleProtocol]) -> BudgetInput<'_> {
        BudgetInput {
            dongles,
            uavs: 10,
            setpoint_rate_hz: 200.0,
            pose_rate_hz: 100.0,
            pose_mode: PoseMode::PackedPose,
            broadcast_repeats: 1,
            poll_rate_hz: 0.0,
            max_utilisation: 0.9,
            rate_base_hz: None,
        }
    }

    #[test]
    fn ten_at_200hz_refused_on_one_pa_accepted_on_cr2_inline() {
        let r = evaluate(&swarm(&[DongleProtocol::PaMaster]));
        assert!(!r.fits());
        assert!(r.message.contains("radio budget exceeded"), "{}", r.message);
        assert!(r.message.contains("Crazyradio 2.0"), "{}", r.message);
        assert!(
            r.message.contains("lower the setpoint rate"),
            "{}",
            r.message
        );
        let cr2 = [DongleProtocol::Cr2Inline; 3];
        let ok = evaluate(&swarm(&cr2));
        assert!(ok.fits(), "{}", ok.message);
        assert_eq!(
            ok.loads.iter().map(|l| l.uavs).collect::<Vec<_>>(),
            vec![4, 3, 3]
        );
        assert!(!evaluate(&swarm(&cr2[..2])).fits());
    }

    #[test]
    fn a_pa_before_99_55_carries_poses_unicast_and_says_so() {
        let three = |p| BudgetInput {
            uavs: 3,
            setpoint_rate_hz: 50.0,
            pose_rate_hz: 50.0,
            broadcast_repeats: 2,
            ..swarm(p)
        };
        let r = evaluate(&three(&[DongleProtocol::PaRelease]));
        assert_eq!(r.loads[0].pose_mode, PoseMode::Unicast);
        // 3 × (50 setpoints + 50 poses) acked packets, no broadcasts.
        assert!((r.loads[0].packets_per_s - 300.0).abs() < 1e-9);
        assert!(r.message.contains("poses unicast"), "{}", r.message);
        let m = evaluate(&three(&[DongleProtocol::PaMaster]));
        assert_eq!(m.loads[0].pose_mode, PoseMode::PackedPose);
        assert!(!m.message.contains("unicast"), "{}", m.message);
        // Four at 50 Hz with 100 Hz poses do not fit a 0.53; the advice names the 99.55 firmware.
        let four = BudgetInput {
            uavs: 4,
            setpoint_rate_hz: 50.0,
            pose_rate_hz: 100.0,
            ..swarm(&[DongleProtocol::PaRelease])
        };
        let r = evaluate(&four);
        assert!(!r.fits(), "{}", r.message);
        assert!(r.message.contains("firmware 99.55"), "{}", r.message);
    }

    #[test]
    fn capacities_match_the_documented_figures() {
        let one = |p, n| {
            let ds = [p];
            let i = BudgetInput {
                uavs: n,
                setpoint_rate_hz: 1.0,
                pose_mode: PoseMode::None,
                ..swarm(&ds)
            };
            1.0 / load(p, n, &i).0 * 1e6 * n as f64
        };
        assert!((one(DongleProtocol::Cr2Inline, 1) - 1428.6).abs() < 1.0);
        assert!((one(DongleProtocol::PaRelease, 1) - 500.0).abs() < 1.0);
        assert!((one(DongleProtocol::Cr2Legacy, 4) - 312.5).abs() < 1.0);
        assert!((one(DongleProtocol::PaMaster, 4) - 333.3).abs() < 1.0);
        assert!(!evaluate(&BudgetInput {
            dongles: &[],
            ..swarm(&[])
        })
        .fits());
    }
}
