//! The per-agent equations of the consensus controller and the trust dynamics, as small pure
//! functions: neighbourhood error (18) and its derivative (19), sliding variable (25), control (46)
//! (controller-math §4–§5), trust τ_ij (59) and the d_ij update (60). The tick
//! ([`super::tick`]) calls these in its CSR loop; tests check them against hand-worked values.

use nalgebra::{Matrix2, Vector2};

use super::params::TrustDiscretisation;

/// The (virtual) leader as seen by every agent that is pinned to it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Leader {
    /// Leader position x_0 \[m\] (world x, y).
    pub pos_m: Vector2<f64>,
    /// Leader velocity ẋ_0 \[m/s\]; zero for the paper's static leader.
    pub vel_mps: Vector2<f64>,
    /// Leader acceleration ẍ_0 \[m/s²\] (feed-forward); zero for the paper's static leader.
    pub acc_mps2: Vector2<f64>,
}

impl Leader {
    /// A static leader at `pos_m` (the paper's case, (15)).
    pub fn fixed(pos_m: Vector2<f64>) -> Self {
        Leader {
            pos_m,
            vel_mps: Vector2::zeros(),
            acc_mps2: Vector2::zeros(),
        }
    }
}

/// Running sums of the neighbourhood error and its derivative for one agent.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorAcc {
    /// e_i \[m\].
    pub e: Vector2<f64>,
    /// ė_i \[m/s\].
    pub e_dot: Vector2<f64>,
}

impl ErrorAcc {
    /// Adds the term of neighbour j: w_ij (xa_j − xa_i) to e and w_ij (ẋ_j − ẋ_i) to ė.
    #[inline]
    pub fn add_neighbour(
        &mut self,
        w_ij: f64,
        xa_i: Vector2<f64>,
        v_i: Vector2<f64>,
        xa_j: Vector2<f64>,
        v_j: Vector2<f64>,
    ) {
        self.e += (xa_j - xa_i) * w_ij;
        self.e_dot += (v_j - v_i) * w_ij;
    }

    /// Adds the leader term: g_i (x_0 − xa_i) to e and g_i (ẋ_0 − ẋ_i) to ė.
    #[inline]
    pub fn add_leader(&mut self, g_i: f64, xa_i: Vector2<f64>, v_i: Vector2<f64>, leader: &Leader) {
        if g_i != 0.0 {
            self.e += (leader.pos_m - xa_i) * g_i;
            self.e_dot += (leader.vel_mps - v_i) * g_i;
        }
    }
}

/// Sliding variable (25): r_i = ė_i + λ e_i.
#[inline]
pub fn sliding(acc: &ErrorAcc, lambda_per_s: f64) -> Vector2<f64> {
    acc.e_dot + acc.e * lambda_per_s
}

/// Control (46) with zero drift: u_i = K r_i − λ ẋ_i, the desired horizontal acceleration \[m/s²\].
///
/// With a moving leader the velocity term is taken relative to the leader and its acceleration is
/// fed forward: u_i = K r_i − λ (ẋ_i − ẋ_0) + ẍ_0, which is (46) exactly for the static leader.
/// (With this choice ṙ = −((L+G)⊗K) r also holds for a moving leader: ė = −Z(ẋ − 1⊗ẋ_0) and
/// ë = −Z(u − 1⊗ẍ_0), so the feed-forward and the relative velocity cancel exactly as in (31).)
#[inline]
pub fn control(
    k: &Matrix2<f64>,
    r_i: Vector2<f64>,
    lambda_per_s: f64,
    v_i: Vector2<f64>,
    leader: &Leader,
) -> Vector2<f64> {
    k * r_i - (v_i - leader.vel_mps) * lambda_per_s + leader.acc_mps2
}

/// Trust (59): τ_ij = θ_ij / (‖xa_j − m_i‖ + θ_ij), m_i the mean alias of i and its neighbours.
#[inline]
pub fn trust_tau(theta_m: f64, xa_j: Vector2<f64>, mean_i: Vector2<f64>) -> f64 {
    trust_tau_sq(theta_m, (xa_j - mean_i).norm_squared())
}

/// [`trust_tau`] from the squared distance ‖xa_j − m_i‖² \[m²\] (the same bits: nalgebra's
/// `norm` is `norm_squared().sqrt()`). Branch-free, so a loop over edges vectorises.
#[inline]
pub fn trust_tau_sq(theta_m: f64, dist_sq_m2: f64) -> f64 {
    theta_m / (dist_sq_m2.sqrt() + theta_m)
}

/// One step of (60), ḋ_ij = η (τ_ij − d_ij), over a tick interval, with the per-tick factor
/// (η dt, or e^{−η dt}) computed once for all edges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrustStep {
    /// d ← d + η dt (τ − d).
    ForwardEuler {
        /// η dt (dimensionless).
        eta_dt: f64,
    },
    /// d ← τ + (d − τ) e^{−η dt}.
    ExactZoh {
        /// e^{−η dt} (dimensionless).
        decay: f64,
    },
}

impl TrustStep {
    /// The step over `dt_s` at rate `eta_per_s` with `disc`.
    pub fn new(eta_per_s: f64, dt_s: f64, disc: TrustDiscretisation) -> Self {
        match disc {
            TrustDiscretisation::ForwardEuler => TrustStep::ForwardEuler {
                eta_dt: dt_s * eta_per_s,
            },
            TrustDiscretisation::ExactZoh => TrustStep::ExactZoh {
                decay: (-eta_per_s * dt_s).exp(),
            },
        }
    }

    /// d_ij after the step towards `tau`.
    #[inline]
    pub fn apply(self, d: f64, tau: f64) -> f64 {
        match self {
            TrustStep::ForwardEuler { eta_dt } => d + eta_dt * (tau - d),
            TrustStep::ExactZoh { decay } => tau + (d - tau) * decay,
        }
    }
}

/// One step of (60), ḋ_ij = η (τ_ij − d_ij), over `dt_s`.
#[inline]
pub fn trust_update(d: f64, tau: f64, eta_per_s: f64, dt_s: f64, disc: TrustDiscretisation) -> f64 {
    TrustStep::new(eta_per_s, dt_s, disc).apply(d, tau)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    #[test]
    fn errors_and_control_by_hand() {
        // Agent i at alias (1, 0) moving (0.2, 0); neighbours: j1 alias (0, 0) at rest, w = 2;
        // j2 alias (1, 1) moving (0, 0.1), w = 1; pinned g = 3 to the leader at (0, 0.5).
        //   e  = 2·((0,0) − (1,0)) + 1·((1,1) − (1,0)) + 3·((0,0.5) − (1,0))
        //      = (−2, 0) + (0, 1) + (−3, 1.5) = (−5, 2.5)
        //   ė  = 2·((0,0) − (0.2,0)) + 1·((0,0.1) − (0.2,0)) + 3·(0 − (0.2,0))
        //      = (−0.4, 0) + (−0.2, 0.1) + (−0.6, 0) = (−1.2, 0.1)
        //   r  = ė + λe with λ = 1: (−6.2, 2.6)
        //   u  = K r − λẋ with K = 0.4 I: (−2.48, 1.04) − (0.2, 0) = (−2.68, 1.04)
        let (xa_i, v_i) = (v(1.0, 0.0), v(0.2, 0.0));
        let mut acc = ErrorAcc::default();
        acc.add_neighbour(2.0, xa_i, v_i, v(0.0, 0.0), v(0.0, 0.0));
        acc.add_neighbour(1.0, xa_i, v_i, v(1.0, 1.0), v(0.0, 0.1));
        acc.add_leader(3.0, xa_i, v_i, &Leader::fixed(v(0.0, 0.5)));
        assert!((acc.e - v(-5.0, 2.5)).norm() < 1e-12);
        assert!((acc.e_dot - v(-1.2, 0.1)).norm() < 1e-12);
        let r = sliding(&acc, 1.0);
        assert!((r - v(-6.2, 2.6)).norm() < 1e-12);
        let u = control(
            &(Matrix2::identity() * 0.4),
            r,
            1.0,
            v_i,
            &Leader::default(),
        );
        assert!((u - v(-2.68, 1.04)).norm() < 1e-12);
    }

    #[test]
    fn moving_leader_terms() {
        // Pinned only (g = 1), on the leader's path: xa = x_0 = (2, 0), ẋ = ẋ_0 = (0.5, 0),
        // ẍ_0 = (0.1, 0). e = 0, ė = 0, r = 0, u = 0 − λ·0 + ẍ_0 = (0.1, 0).
        let leader = Leader {
            pos_m: v(2.0, 0.0),
            vel_mps: v(0.5, 0.0),
            acc_mps2: v(0.1, 0.0),
        };
        let mut acc = ErrorAcc::default();
        acc.add_leader(1.0, v(2.0, 0.0), v(0.5, 0.0), &leader);
        let r = sliding(&acc, 1.0);
        assert_eq!(r, v(0.0, 0.0));
        let u = control(&Matrix2::identity(), r, 1.0, v(0.5, 0.0), &leader);
        assert!((u - v(0.1, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn trust_by_hand() {
        // θ = 0.1, ‖xa_j − m‖ = ‖(0.3, 0.4)‖ = 0.5 → τ = 0.1/0.6 = 1/6.
        let tau = trust_tau(0.1, v(0.3, 0.4), v(0.0, 0.0));
        assert!((tau - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(trust_tau(0.1, v(1.0, 1.0), v(1.0, 1.0)), 1.0);
        // Euler: d = 1, τ = 1/6, η = 2, dt = 0.005: 1 + 0.01·(1/6 − 1) = 0.991666…
        let d = trust_update(1.0, tau, 2.0, 0.005, TrustDiscretisation::ForwardEuler);
        assert!((d - (1.0 - 0.01 * 5.0 / 6.0)).abs() < 1e-15);
        // ZOH: 1/6 + (5/6)·e^{−0.01} = 0.991708…; differs from Euler by (5/6)(e^{−0.01} − 0.99)
        // ≈ 4.2e-5, i.e. O((η dt)²)|d − τ| as controller-math §5 says.
        let z = trust_update(1.0, tau, 2.0, 0.005, TrustDiscretisation::ExactZoh);
        assert!((z - (1.0 / 6.0 + 5.0 / 6.0 * (-0.01f64).exp())).abs() < 1e-15);
        assert!((z - d - 5.0 / 6.0 * ((-0.01f64).exp() - 0.99)).abs() < 1e-15);
    }
}
