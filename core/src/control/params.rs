//! Plain, validated parameter structs for the controller: the consensus gains, the attitude
//! convention, the altitude/yaw holds and the trust dynamics. The YAML config is mapped into these by
//! the caller; this module does not know about the config file.

use nalgebra::Matrix2;

use super::bound::{riccati_gain, BoundError};

/// Standard gravity used throughout the controller \[m/s²\].
pub const GRAVITY_MPS2: f64 = 9.81;

/// Open-loop level descent thrust as a share of a UAV's own hover thrust: 85 %, i.e. about
/// 1.5 m/s² downward at first, so the descent never climbs whatever the airframe.
pub const DESCENT_SHARE_OF_HOVER: f64 = 0.85;

/// A parameter that failed validation. Each variant names the field at fault.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A value is NaN or infinite.
    #[error("{field} must be finite")]
    NonFinite {
        /// The field name.
        field: &'static str,
    },
    /// A value is outside its allowed range.
    #[error("{field} = {value} is out of range ({range})")]
    OutOfRange {
        /// The field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        range: &'static str,
    },
    /// A matrix is not square.
    #[error("{field} must be square, got {rows}x{cols}")]
    NotSquare {
        /// The field name.
        field: &'static str,
        /// Rows given.
        rows: usize,
        /// Columns given.
        cols: usize,
    },
    /// A vector or matrix has the wrong length for the number of UAVs.
    #[error("{field} has length {got}, expected {expected}")]
    DimensionMismatch {
        /// The field name.
        field: &'static str,
        /// The expected length.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// An adjacency weight is negative.
    #[error("adjacency weight a[{row}][{col}] = {value} is negative")]
    NegativeWeight {
        /// Row (the UAV using the information).
        row: usize,
        /// Column (the UAV providing it).
        col: usize,
        /// The weight given.
        value: f64,
    },
    /// The adjacency matrix has a nonzero diagonal entry.
    #[error("adjacency a[{index}][{index}] must be 0 (no self loops)")]
    SelfLoop {
        /// The agent index.
        index: usize,
    },
    /// A per-UAV value is outside its allowed range (or not finite).
    #[error("UAV {index}: {field} = {value} is out of range ({range})")]
    UavOutOfRange {
        /// The UAV index.
        index: usize,
        /// The field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        range: &'static str,
    },
    /// No agent sees the leader (Assumption 2 needs at least one g_i > 0).
    #[error("at least one pinning gain g_i must be positive")]
    NoPinning,
    /// The graph has no UAVs.
    #[error("the graph must have at least one UAV")]
    Empty,
    /// The Riccati gain could not be computed from Q and R.
    #[error("gain design failed: {0}")]
    Gain(#[from] BoundError),
}

pub(crate) fn finite(field: &'static str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ParamError::NonFinite { field })
    }
}

pub(crate) fn positive(field: &'static str, v: f64) -> Result<f64, ParamError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(ParamError::OutOfRange {
            field,
            value: v,
            range: "> 0",
        })
    }
}

pub(crate) fn non_negative(field: &'static str, v: f64) -> Result<f64, ParamError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(ParamError::OutOfRange {
            field,
            value: v,
            range: ">= 0",
        })
    }
}

/// How a desired horizontal acceleration becomes roll and pitch setpoints (controller-math §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AttitudeConvention {
    /// Crazyflie legacy RPYT setpoint in the VICON world frame (x forward, y left, z up):
    /// `pitch = −a_x'/g`, `roll = −a_y'/g`. A positive roll accelerates toward −y, a positive pitch
    /// toward −x. Use this for flight.
    #[default]
    Crazyflie,
    /// The paper's (6)/(63) in a y-right (NED-like) frame: `pitch = −a_x'/g`, `roll = +a_y'/g`.
    /// In the lab's z-up frame the y loop then has positive feedback and **diverges**; kept only to
    /// reproduce the paper's formula and to test that trap.
    Paper,
}

/// Gains of the consensus law (46) and the command mapping (63).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerParams {
    /// Sliding-surface gain λ \[1/s\] (equal for every UAV, as Theorem 1 assumes).
    pub lambda_per_s: f64,
    /// Spatial gain K = R⁻¹P (2×2, acts on r_i) \[1/s\].
    pub k: Matrix2<f64>,
    /// Roll and pitch setpoints are clipped to ±this \[deg\].
    pub tilt_limit_deg: f64,
    /// Sign convention of the roll/pitch mapping.
    pub convention: AttitudeConvention,
    /// Tick period the trust and integrators are discretised with when a tick interval is not
    /// available (the first tick) \[s\]. Measured intervals are clamped to `[0, 4·period]`.
    pub period_s: f64,
}

impl ControllerParams {
    /// Validated parameters with an explicit gain K.
    pub fn new(
        lambda_per_s: f64,
        k: Matrix2<f64>,
        tilt_limit_deg: f64,
        convention: AttitudeConvention,
        period_s: f64,
    ) -> Result<Self, ParamError> {
        positive("lambda_per_s", lambda_per_s)?;
        if k.iter().any(|v| !v.is_finite()) {
            return Err(ParamError::NonFinite { field: "k" });
        }
        positive("tilt_limit_deg", tilt_limit_deg)?;
        if tilt_limit_deg > 45.0 {
            return Err(ParamError::OutOfRange {
                field: "tilt_limit_deg",
                value: tilt_limit_deg,
                range: "(0, 45]",
            });
        }
        positive("period_s", period_s)?;
        Ok(ControllerParams {
            lambda_per_s,
            k,
            tilt_limit_deg,
            convention,
            period_s,
        })
    }

    /// Validated parameters with K designed from the Riccati weights Q and R of (49).
    pub fn from_riccati(
        lambda_per_s: f64,
        q: &Matrix2<f64>,
        r: &Matrix2<f64>,
        tilt_limit_deg: f64,
        convention: AttitudeConvention,
        period_s: f64,
    ) -> Result<Self, ParamError> {
        let (_p, k) = riccati_gain(q, r)?;
        Self::new(lambda_per_s, k, tilt_limit_deg, convention, period_s)
    }
}

impl Default for ControllerParams {
    /// controller-math §9: λ = 1 s⁻¹, K = 0.4 I (Q = 0.16 I, R = I), ±20°, Crazyflie convention,
    /// 200 Hz.
    fn default() -> Self {
        ControllerParams {
            lambda_per_s: 1.0,
            k: Matrix2::identity() * 0.4,
            tilt_limit_deg: 20.0,
            convention: AttitudeConvention::Crazyflie,
            period_s: 0.005,
        }
    }
}

/// Altitude and yaw holds (controller-math §7), plus the ramps used by take-off and landing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldParams {
    /// Proportional altitude gain k_pz \[1/s²\].
    pub kp_z: f64,
    /// Derivative altitude gain k_dz \[1/s\].
    pub kd_z: f64,
    /// Integral altitude gain k_iz \[1/s³\] (0 disables the integrator).
    pub ki_z: f64,
    /// The integral term's contribution is clamped to ±this \[m/s²\].
    pub i_limit_mps2: f64,
    /// Thrust command at hover \[PWM, 0..65535\]: the swarm-wide value, used for every UAV
    /// unless the tick is given per-UAV [`UavThrust`]s (one per airframe calibration).
    pub hover_pwm: f64,
    /// Lower thrust clip while flying \[PWM\].
    pub min_pwm: f64,
    /// Upper thrust clip \[PWM\].
    pub max_pwm: f64,
    /// Yaw P gain k_ψ \[1/s\].
    pub kp_yaw: f64,
    /// Yaw reference ψ_ref \[rad\], counter-clockwise positive (z up).
    pub yaw_ref_rad: f64,
    /// Yaw-rate command limit \[deg/s\].
    pub max_yaw_rate_dps: f64,
    /// Flight altitude reached by take-off and held afterwards \[m\].
    pub altitude_m: f64,
    /// Take-off ramp start, after entering TakingOff \[s\].
    pub takeoff_ramp_start_s: f64,
    /// Take-off ramp end \[s\]; z_ref follows a cosine from ground to `altitude_m` in between.
    pub takeoff_ramp_end_s: f64,
    /// Landing ramp duration: z_ref follows a cosine from the landing-start height to the ground \[s\].
    pub landing_ramp_s: f64,
    /// Open-loop level descent thrust (emergency land, or a UAV without mocap) \[PWM\]: the
    /// swarm-wide value, overridden per UAV like `hover_pwm`.
    pub descent_pwm: f64,
}

/// One UAV's thrust calibration: what its own airframe needs to hover, and its open-loop level
/// descent thrust. A swarm can mix airframes (a Crazyflie 2.1 and a heavier brushless one), so
/// each UAV's altitude hold scales from its own hover thrust.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavThrust {
    /// Thrust command at hover \[PWM, 0..65535\], within the hold's `[min_pwm, max_pwm]`.
    pub hover_pwm: f64,
    /// Open-loop level descent thrust \[PWM\], in `[0, max_pwm]`.
    pub descent_pwm: f64,
}

impl UavThrust {
    /// Hover at `hover_pwm`, descend at [`DESCENT_SHARE_OF_HOVER`] of it.
    pub fn from_hover(hover_pwm: f64) -> Self {
        UavThrust {
            hover_pwm,
            descent_pwm: DESCENT_SHARE_OF_HOVER * hover_pwm,
        }
    }

    /// Checks UAV `index`'s values against the clip range of `hold` (the same rules as
    /// [`HoldParams::validate`] applies to the swarm-wide values).
    pub fn validate(self, hold: &HoldParams, index: usize) -> Result<Self, ParamError> {
        let out = |field, value, range| ParamError::UavOutOfRange {
            index,
            field,
            value,
            range,
        };
        if !(self.hover_pwm.is_finite()
            && self.hover_pwm > 0.0
            && hold.min_pwm <= self.hover_pwm
            && self.hover_pwm <= hold.max_pwm)
        {
            return Err(out(
                "hover_pwm",
                self.hover_pwm,
                "0 < hover_pwm, min_pwm <= hover_pwm <= max_pwm",
            ));
        }
        if !(self.descent_pwm.is_finite()
            && self.descent_pwm >= 0.0
            && self.descent_pwm <= hold.max_pwm)
        {
            return Err(out(
                "descent_pwm",
                self.descent_pwm,
                "0 <= descent_pwm <= max_pwm",
            ));
        }
        Ok(self)
    }
}

impl HoldParams {
    /// The swarm-wide hover and descent thrust.
    pub fn thrust(&self) -> UavThrust {
        UavThrust {
            hover_pwm: self.hover_pwm,
            descent_pwm: self.descent_pwm,
        }
    }

    /// These holds with one UAV's own hover and descent thrust.
    pub fn with_thrust(self, thrust: UavThrust) -> Self {
        HoldParams {
            hover_pwm: thrust.hover_pwm,
            descent_pwm: thrust.descent_pwm,
            ..self
        }
    }

    /// Checks every field; see the field docs for the ranges.
    pub fn validate(self) -> Result<Self, ParamError> {
        non_negative("kp_z", self.kp_z)?;
        non_negative("kd_z", self.kd_z)?;
        non_negative("ki_z", self.ki_z)?;
        non_negative("i_limit_mps2", self.i_limit_mps2)?;
        positive("hover_pwm", self.hover_pwm)?;
        non_negative("min_pwm", self.min_pwm)?;
        positive("max_pwm", self.max_pwm)?;
        if !(self.min_pwm <= self.hover_pwm
            && self.hover_pwm <= self.max_pwm
            && self.max_pwm <= 65535.0)
        {
            return Err(ParamError::OutOfRange {
                field: "hover_pwm",
                value: self.hover_pwm,
                range: "min_pwm <= hover_pwm <= max_pwm <= 65535",
            });
        }
        non_negative("kp_yaw", self.kp_yaw)?;
        finite("yaw_ref_rad", self.yaw_ref_rad)?;
        positive("max_yaw_rate_dps", self.max_yaw_rate_dps)?;
        positive("altitude_m", self.altitude_m)?;
        non_negative("takeoff_ramp_start_s", self.takeoff_ramp_start_s)?;
        positive("takeoff_ramp_end_s", self.takeoff_ramp_end_s)?;
        if self.takeoff_ramp_end_s <= self.takeoff_ramp_start_s {
            return Err(ParamError::OutOfRange {
                field: "takeoff_ramp_end_s",
                value: self.takeoff_ramp_end_s,
                range: "> takeoff_ramp_start_s",
            });
        }
        positive("landing_ramp_s", self.landing_ramp_s)?;
        non_negative("descent_pwm", self.descent_pwm)?;
        if self.descent_pwm > self.max_pwm {
            return Err(ParamError::OutOfRange {
                field: "descent_pwm",
                value: self.descent_pwm,
                range: "<= max_pwm",
            });
        }
        Ok(self)
    }
}

impl Default for HoldParams {
    /// controller-math §7: ω = 2.5 rad/s, ζ = 1 → k_pz = 6.25, k_dz = 5; k_iz = 1.5 clamped at
    /// ±2 m/s²; hover 40000 PWM clipped to [10000, 60000]; k_ψ = 2 s⁻¹, ≤ 90°/s; 0.7 m; take-off ramp
    /// 0.5–3.0 s; 3 s landing ramp; descent at 85 % of hover.
    fn default() -> Self {
        HoldParams {
            kp_z: 6.25,
            kd_z: 5.0,
            ki_z: 1.5,
            i_limit_mps2: 2.0,
            hover_pwm: 40000.0,
            min_pwm: 10000.0,
            max_pwm: 60000.0,
            kp_yaw: 2.0,
            yaw_ref_rad: 0.0,
            max_yaw_rate_dps: 90.0,
            altitude_m: 0.7,
            takeoff_ramp_start_s: 0.5,
            takeoff_ramp_end_s: 3.0,
            landing_ramp_s: 3.0,
            descent_pwm: 34000.0,
        }
    }
}

/// How the trust ODE (60) is discretised at the tick period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrustDiscretisation {
    /// d ← d + dt·η·(τ − d) (controller-math §5). The default.
    #[default]
    ForwardEuler,
    /// d ← τ + (d − τ)·e^{−η dt}, exact for τ held over the tick.
    ExactZoh,
}

/// Trust dynamics (59)–(60).
#[derive(Debug, Clone, PartialEq)]
pub struct TrustParams {
    /// Trust on: weights a_ij become d_ij·a_ij. Off: d_ij ≡ 1.
    pub enabled: bool,
    /// Trust rate η \[1/s\].
    pub eta_per_s: f64,
    /// Default trust distance θ_ij \[m\].
    pub theta_m: f64,
    /// Per-edge overrides `(i, j, θ_ij)`: i's trust in j uses θ_ij.
    pub theta_overrides: Vec<(usize, usize, f64)>,
    /// Discretisation of (60).
    pub discretisation: TrustDiscretisation,
}

impl TrustParams {
    /// Checks η > 0, θ > 0 everywhere, and η·4·period ≤ 1 (so the Euler step stays a convex
    /// combination even for a late tick).
    pub fn validate(self, period_s: f64) -> Result<Self, ParamError> {
        positive("eta_per_s", self.eta_per_s)?;
        positive("theta_m", self.theta_m)?;
        for &(_, _, th) in &self.theta_overrides {
            positive("theta_overrides", th)?;
        }
        if self.eta_per_s * 4.0 * period_s > 1.0 {
            return Err(ParamError::OutOfRange {
                field: "eta_per_s",
                value: self.eta_per_s,
                range: "eta * 4 * period <= 1",
            });
        }
        Ok(self)
    }
}

impl Default for TrustParams {
    /// controller-math §9: on, η = 2 s⁻¹, θ = 0.1 m, forward Euler.
    fn default() -> Self {
        TrustParams {
            enabled: true,
            eta_per_s: 2.0,
            theta_m: 0.1,
            theta_overrides: Vec::new(),
            discretisation: TrustDiscretisation::ForwardEuler,
        }
    }
}
