//! Load-time analysis that needs more than one config section: the radio budget per dongle
//! (`radio::link::budget`) and Lemma 1 for M = L + G (`control::bound`). A config that fails either
//! is refused, with a message that says what to change.

use radio::link::budget::{self, BudgetInput, BudgetReport, DongleProtocol, PoseMode};
use radio::uri::{DataRate, DongleSelector, Uri};

use super::dongle::DongleFirmware;
use super::error::{ConfigError, Problem};
use super::types::{Graph, PoseStreaming, RadioConfig, Robot};
use crate::control::bound;

/// Highest busy fraction of a dongle's time the budget allows (headroom for retries).
pub const MAX_DONGLE_UTILISATION: f64 = 0.9;

/// The budget of one dongle and the robots on it.
#[derive(Debug, Clone)]
pub struct DongleBudget {
    /// The dongle.
    pub selector: DongleSelector,
    /// The protocol assumed for it.
    pub protocol: DongleProtocol,
    /// True when `radio.dongles` does not declare it, so the slowest kind (PA 0.53) is assumed.
    pub assumed: bool,
    /// The firmware budgeted: declared, or the unkind case of the kind (PA 0.53, CR2 1.x).
    pub firmware: DongleFirmware,
    /// True when the firmware was not declared and `firmware` is the assumed unkind case.
    pub firmware_assumed: bool,
    /// A Crazyradio 2.0 declared in inline mode carries a Crazyflie at another rate than 2M:
    /// inline mode reaches only 2M (protocol notes §0.5), so the driver runs this dongle in legacy
    /// mode and the budget counts it as `Cr2Legacy`.
    pub inline_fallback: bool,
    /// Robots on it, by name.
    pub robots: Vec<String>,
    /// The verdict.
    pub report: BudgetReport,
}

/// (protocol, firmware, kind assumed, firmware assumed) of a dongle.
fn protocol_of(
    radio: &RadioConfig,
    sel: &DongleSelector,
) -> (DongleProtocol, DongleFirmware, bool, bool) {
    match radio.dongle(sel) {
        Some(d) => (
            d.protocol(),
            d.firmware_or_assumed(),
            false,
            d.firmware.is_none(),
        ),
        None => (
            DongleProtocol::PaRelease,
            DongleFirmware::PaRelease053,
            true,
            true,
        ),
    }
}

/// The radio budget of every dongle the robots use (robots on `udp://` use none); advice names
/// rates the config accepts (divisors of `control_rate_hz`).
pub fn radio_budget(
    radio: &RadioConfig,
    robots: &[Robot],
    control_rate_hz: u32,
) -> Vec<DongleBudget> {
    let mut out: Vec<DongleBudget> = Vec::new();
    for r in robots {
        if let Uri::Radio(u) = &r.uri {
            let not_2m = u.rate != DataRate::Dr2M;
            match out.iter_mut().find(|d| d.selector == u.dongle) {
                Some(d) => {
                    d.robots.push(r.name.clone());
                    d.inline_fallback |= not_2m && d.protocol == DongleProtocol::Cr2Inline;
                }
                None => {
                    let (protocol, firmware, assumed, firmware_assumed) =
                        protocol_of(radio, &u.dongle);
                    out.push(DongleBudget {
                        selector: u.dongle,
                        protocol,
                        assumed,
                        firmware,
                        firmware_assumed,
                        inline_fallback: not_2m && protocol == DongleProtocol::Cr2Inline,
                        robots: vec![r.name.clone()],
                        report: BudgetReport {
                            loads: Vec::new(),
                            max_utilisation: MAX_DONGLE_UTILISATION,
                            message: String::new(),
                        },
                    });
                }
            }
        }
    }
    let pose_mode = match radio.pose_streaming {
        PoseStreaming::PackedBroadcast => PoseMode::PackedPose,
        PoseStreaming::Unicast => PoseMode::Unicast,
    };
    for d in &mut out {
        if d.inline_fallback {
            d.protocol = DongleProtocol::Cr2Legacy;
        }
        let dongles = [d.protocol];
        d.report = budget::evaluate(&BudgetInput {
            dongles: &dongles,
            uavs: d.robots.len(),
            setpoint_rate_hz: f64::from(radio.setpoint_rate_hz.get()),
            pose_rate_hz: f64::from(radio.pose_rate_hz.get()),
            pose_mode,
            broadcast_repeats: radio.broadcast_repeats,
            poll_rate_hz: 0.0,
            max_utilisation: MAX_DONGLE_UTILISATION,
            rate_base_hz: Some(control_rate_hz),
        });
        if d.inline_fallback {
            d.report.message.push_str(
                "; legacy mode: inline mode reaches only 2M Crazyflies (the Crazyradio 2.0 sends \
                 inline 1M packets at 2M), so the driver leaves it for this dongle",
            );
        }
    }
    out
}

/// Refuse a config whose robots do not fit on their dongles. A dongle whose kind is not declared
/// in `radio.dongles` is assumed to be the slowest (a Crazyradio PA on 0.53): over that budget the
/// config is refused too, saying to declare the kind (`flockd run` re-checks with the real
/// dongle before take-off).
pub(crate) fn check_radio_budget(
    radio: &RadioConfig,
    robots: &[Robot],
    control_rate_hz: u32,
) -> Result<(), ConfigError> {
    for d in radio_budget(radio, robots, control_rate_hz) {
        if !d.report.fits() {
            let mut message = d.report.message;
            if d.assumed {
                message.push_str(&format!(
                    "; its kind is not declared, so the slowest, a {}, is assumed: declare it in \
                     radio.dongles[] (e.g. `- {{ dongle: {}, kind: crazyradio2 }}`) if yours is \
                     faster",
                    d.protocol, d.selector
                ));
            }
            if d.firmware_assumed && !d.assumed {
                message.push_str(&format!(
                    "; its firmware is not declared: {} assumed (radio.dongles[].firmware)",
                    d.firmware
                ));
            }
            return Err(ConfigError::invalid(
                "radio",
                Problem::RadioBudget {
                    dongle: d.selector.to_string(),
                    message,
                },
            ));
        }
    }
    Ok(())
}

/// Lemma 1 must hold for M = L + G, or the stability proof (and the bound (58)) does not apply.
pub(crate) fn check_lemma1(graph: &Graph) -> Result<bound::Lemma1Report, ConfigError> {
    bound::lemma1(&graph.l_plus_g()).map_err(|e| ConfigError::invalid("graph", Problem::Lemma1(e)))
}

/// The stability analysis of a config (controller-math §8): Lemma 1, the Riccati gain, and the
/// bound (58) for the configured noise bounds with both choices of Lyapunov matrix.
#[derive(Debug, Clone)]
pub struct Stability {
    /// Lemma 1 for M = L + G.
    pub lemma1: bound::Lemma1Report,
    /// Riccati P of (49).
    pub p: nalgebra::Matrix2<f64>,
    /// K = R⁻¹ P.
    pub k: nalgebra::Matrix2<f64>,
    /// The bound with 𝒫 = W ⊗ P.
    pub bound_lemma1: Result<bound::BoundReport, bound::BoundError>,
    /// The bound with the Lyapunov-equation 𝒫 (small swarms only).
    pub bound_lyapunov: Result<bound::BoundReport, bound::BoundError>,
}

/// Compute [`Stability`] for a validated config.
pub fn stability(c: &super::Config) -> Result<Stability, bound::BoundError> {
    let m = c.graph.l_plus_g();
    let lemma1 = bound::lemma1(&m)?;
    let (p, k) = bound::riccati_gain(&c.controller.q, &c.controller.r)?;
    let nb = c.controller.noise.bounds(c.robots.len());
    let inputs = |choice| bound::BoundInputs {
        m: m.clone(),
        q_ric: c.controller.q,
        r_ric: c.controller.r,
        lambda_per_s: c.controller.lambda_per_s,
        drift: nalgebra::Matrix2::zeros(),
        mu1_bound_m: nb.mu1_m,
        mu2_bound_mps: nb.mu2_mps,
        mu0_bound_m: nb.mu0_m,
        choice,
    };
    Ok(Stability {
        lemma1,
        p,
        k,
        bound_lemma1: bound::uub_bound(&inputs(bound::LyapunovChoice::Lemma1)),
        bound_lyapunov: bound::uub_bound(&inputs(bound::LyapunovChoice::Lyapunov)),
    })
}
