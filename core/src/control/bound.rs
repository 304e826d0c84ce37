//! Offline design and analysis (controller-math §8, §9): Lemma 1 for M = L + G, the Riccati gain
//! of (49), and the uniform-ultimate-boundedness bound (58), corrected. Not on the per-tick path:
//! these allocate freely.

use nalgebra::{DMatrix, DVector, Matrix2, SymmetricEigen};

/// Tolerance for symmetry checks, relative to the largest entry.
const SYM_TOL: f64 = 1e-9;

/// A matrix whose smallest/largest singular value ratio is below this counts as singular.
const SINGULAR_RCOND: f64 = 1e-12;

/// Largest N·n for which the `lyapunov` choice of 𝒫 is solved (its Kronecker system has
/// (N n)² unknowns).
pub const LYAPUNOV_MAX_DIM: usize = 40;

/// Why a design or bound computation failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// A matrix is not square.
    #[error("{what} is not square ({rows}x{cols})")]
    NotSquare {
        /// Which matrix.
        what: &'static str,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// A matrix contains NaN or infinity.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which matrix or value.
        what: &'static str,
    },
    /// A matrix that must be invertible is singular.
    #[error("{what} is singular")]
    Singular {
        /// Which matrix.
        what: &'static str,
    },
    /// q = M⁻¹1 has a non-positive entry: M is not a nonsingular M-matrix (e.g. the graph is not
    /// connected to the leader).
    #[error("Lemma 1 fails: q = M^-1 1 has q[{index}] = {value} <= 0 (M is not a nonsingular M-matrix; is every agent connected to the leader?)")]
    NonPositiveQ {
        /// Agent index.
        index: usize,
        /// The offending q_i.
        value: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("{what} is not symmetric")]
    NotSymmetric {
        /// Which matrix.
        what: &'static str,
    },
    /// A matrix that must be positive definite is not.
    #[error("{what} is not positive definite (min eigenvalue {min_eigenvalue})")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// A scalar input is out of range.
    #[error("{what} = {value} is out of range")]
    OutOfRange {
        /// Which input.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// The Lyapunov solve is limited to N·n ≤ `max`.
    #[error("Lyapunov solve for N*n = {dim} exceeds the limit {max}")]
    TooLarge {
        /// N·n requested.
        dim: usize,
        /// The limit.
        max: usize,
    },
}

/// Lemma 1 for M = L + G (Das & Lewis): q = M⁻¹1, W = diag(1/q_i), Q_L = W M + Mᵀ W > 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Lemma1Report {
    /// q = M⁻¹ 1_N (all entries > 0).
    pub q: DVector<f64>,
    /// W = diag(1/q_i).
    pub w: DMatrix<f64>,
    /// Q_L = W M + Mᵀ W.
    pub q_l: DMatrix<f64>,
    /// λ_min(Q_L) > 0.
    pub min_eigenvalue: f64,
}

/// True for a positive number (false for NaN).
fn positive(v: f64) -> bool {
    v > 0.0
}

fn check_square(what: &'static str, m: &DMatrix<f64>) -> Result<(), BoundError> {
    if m.nrows() != m.ncols() {
        return Err(BoundError::NotSquare {
            what,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(BoundError::NonFinite { what });
    }
    Ok(())
}

fn min_max_eig_sym(m: &DMatrix<f64>) -> (f64, f64) {
    let e = SymmetricEigen::new(m.clone()).eigenvalues;
    let min = e.iter().copied().fold(f64::INFINITY, f64::min);
    let max = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (min, max)
}

fn sym(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

fn sigma_max(m: &DMatrix<f64>) -> f64 {
    m.singular_values().iter().copied().fold(0.0, f64::max)
}

/// Lemma 1: checks that M is a nonsingular M-matrix in the sense needed by the proof and returns
/// the weights W used for 𝒫 = W ⊗ P.
pub fn lemma1(m: &DMatrix<f64>) -> Result<Lemma1Report, BoundError> {
    check_square("M", m)?;
    let n = m.nrows();
    let sv = m.singular_values();
    let s_max = sv.iter().copied().fold(0.0, f64::max);
    let s_min = sv.iter().copied().fold(f64::INFINITY, f64::min);
    if !positive(s_min - SINGULAR_RCOND * s_max) {
        return Err(BoundError::Singular { what: "M = L + G" });
    }
    let ones = DVector::from_element(n, 1.0);
    let q = m
        .clone()
        .lu()
        .solve(&ones)
        .ok_or(BoundError::Singular { what: "M = L + G" })?;
    if let Some((index, &value)) = q.iter().enumerate().find(|(_, &v)| !positive(v)) {
        return Err(BoundError::NonPositiveQ { index, value });
    }
    let w = DMatrix::from_diagonal(&q.map(|v| 1.0 / v));
    let q_l = &w * m + m.transpose() * &w;
    let (min_eigenvalue, _) = min_max_eig_sym(&q_l);
    if !positive(min_eigenvalue) {
        return Err(BoundError::NotPositiveDefinite {
            what: "Q_L = W M + M^T W",
            min_eigenvalue,
        });
    }
    Ok(Lemma1Report {
        q,
        w,
        q_l,
        min_eigenvalue,
    })
}

fn check_spd2(
    what: &'static str,
    m: &Matrix2<f64>,
) -> Result<SymmetricEigen<f64, nalgebra::U2>, BoundError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(BoundError::NonFinite { what });
    }
    let scale = m.amax().max(1.0);
    if (m - m.transpose()).amax() > SYM_TOL * scale {
        return Err(BoundError::NotSymmetric { what });
    }
    let e = SymmetricEigen::new((m + m.transpose()) * 0.5);
    let min_eigenvalue = e.eigenvalues.min();
    if !positive(min_eigenvalue) {
        return Err(BoundError::NotPositiveDefinite {
            what,
            min_eigenvalue,
        });
    }
    Ok(e)
}

fn spd_pow(e: &SymmetricEigen<f64, nalgebra::U2>, p: f64) -> Matrix2<f64> {
    let d = Matrix2::from_diagonal(&e.eigenvalues.map(|v| v.powf(p)));
    e.eigenvectors * d * e.eigenvectors.transpose()
}

/// The gain of (49): P is the unique SPD solution of 0 = Q − P R⁻¹ P (the CARE for ṙ = u_r),
/// P = R # Q = R^{1/2}(R^{-1/2} Q R^{-1/2})^{1/2} R^{1/2}; returns (P, K = R⁻¹P).
pub fn riccati_gain(
    q: &Matrix2<f64>,
    r: &Matrix2<f64>,
) -> Result<(Matrix2<f64>, Matrix2<f64>), BoundError> {
    check_spd2("Q (Riccati weight)", q)?;
    let er = check_spd2("R (Riccati weight)", r)?;
    let r_half = spd_pow(&er, 0.5);
    let r_mhalf = spd_pow(&er, -0.5);
    let inner = r_mhalf * q * r_mhalf;
    let ei = SymmetricEigen::new((inner + inner.transpose()) * 0.5);
    let p = r_half * spd_pow(&ei, 0.5) * r_half;
    let p = (p + p.transpose()) * 0.5;
    let k = spd_pow(&er, -1.0) * p;
    Ok((p, k))
}

/// Which Lyapunov matrix 𝒫 the bound uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LyapunovChoice {
    /// 𝒫 = W ⊗ P (Lemma 1's W, the Riccati P): the paper's intent.
    Lemma1,
    /// 𝒫 solves (Z K_g)ᵀ 𝒫 + 𝒫 (Z K_g) = I (c0 = ½). Limited to N·n ≤ [`LYAPUNOV_MAX_DIM`].
    Lyapunov,
}

/// Inputs of the bound (58).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundInputs {
    /// M = L + G (N×N).
    pub m: DMatrix<f64>,
    /// Riccati weight Q of (49) (2×2 SPD).
    pub q_ric: Matrix2<f64>,
    /// Riccati weight R of (49) (2×2 SPD).
    pub r_ric: Matrix2<f64>,
    /// λ \[1/s\] (equal for all agents).
    pub lambda_per_s: f64,
    /// Drift matrix A (n×n) of the position-level model; zero for the double integrator (§3).
    pub drift: Matrix2<f64>,
    /// Bound on the stacked position noise ‖μ1‖ \[m\].
    pub mu1_bound_m: f64,
    /// Bound on the stacked velocity noise ‖μ2‖ \[m/s\].
    pub mu2_bound_mps: f64,
    /// Bound on the leader noise ‖μ0‖ \[m\].
    pub mu0_bound_m: f64,
    /// Choice of 𝒫.
    pub choice: LyapunovChoice,
}

/// The constants and radii of (58), corrected (controller-math §8).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundReport {
    /// c0 = λ_min(sym(𝒫 Z K_g)).
    pub c0: f64,
    /// c1 = σ̄(𝒫(Z^A + Z K_g Z_λ)).
    pub c1: f64,
    /// c2 = σ̄(𝒫(Z_λ + Z K_g Z)).
    pub c2: f64,
    /// c3 = σ̄(𝒫 Z K_g Z_λ).
    pub c3: f64,
    /// ρ: V̇ < 0 for ‖r‖ > ρ.
    pub rho: f64,
    /// Ultimate bound on ‖r‖: ρ √(λ_max(𝒫)/λ_min(𝒫)).
    pub r_ult: f64,
    /// Ultimate bound on the stacked neighbourhood error ‖e‖: r_ult / λ \[m\].
    pub e_ult_m: f64,
    /// Ultimate bound on the stacked slot error ‖x^a − 1⊗x_0‖: ‖M⁻¹‖₂ e_ult \[m\].
    pub delta_ult_m: f64,
    /// The 𝒫 used (N n × N n).
    pub p_big: DMatrix<f64>,
}

fn mat2_dyn(m: &Matrix2<f64>) -> DMatrix<f64> {
    DMatrix::from_iterator(2, 2, m.iter().copied())
}

/// Solves Aᵀ X + X A = C for X by vectorisation: (I ⊗ Aᵀ + Aᵀ ⊗ I) vec X = vec C.
fn solve_lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, BoundError> {
    let d = a.nrows();
    let id = DMatrix::<f64>::identity(d, d);
    let at = a.transpose();
    let big = id.kronecker(&at) + at.kronecker(&id);
    let rhs = DVector::from_iterator(d * d, c.iter().copied());
    let x = big.lu().solve(&rhs).ok_or(BoundError::Singular {
        what: "Lyapunov operator",
    })?;
    Ok(DMatrix::from_iterator(d, d, x.iter().copied()))
}

/// The bound (58) and the ultimate bounds derived from it.
pub fn uub_bound(inp: &BoundInputs) -> Result<BoundReport, BoundError> {
    check_square("M", &inp.m)?;
    for (what, v) in [
        ("lambda_per_s", inp.lambda_per_s),
        ("mu1_bound_m", inp.mu1_bound_m),
        ("mu2_bound_mps", inp.mu2_bound_mps),
        ("mu0_bound_m", inp.mu0_bound_m),
    ] {
        if !v.is_finite() || v < 0.0 || (what == "lambda_per_s" && v <= 0.0) {
            return Err(BoundError::OutOfRange { what, value: v });
        }
    }
    if inp.drift.iter().any(|v| !v.is_finite()) {
        return Err(BoundError::NonFinite { what: "drift" });
    }
    let n_agents = inp.m.nrows();
    let dim = n_agents * 2;
    let (p, k) = riccati_gain(&inp.q_ric, &inp.r_ric)?;
    let i2 = DMatrix::<f64>::identity(2, 2);
    let i_n = DMatrix::<f64>::identity(n_agents, n_agents);
    let z = inp.m.kronecker(&i2);
    let kg = i_n.kronecker(&mat2_dyn(&k));
    let z_lambda = &z * inp.lambda_per_s;
    let z_a = inp.m.kronecker(&mat2_dyn(&inp.drift));
    let zk = &z * &kg;
    let p_big = match inp.choice {
        LyapunovChoice::Lemma1 => {
            let l1 = lemma1(&inp.m)?;
            l1.w.kronecker(&mat2_dyn(&p))
        }
        LyapunovChoice::Lyapunov => {
            if dim > LYAPUNOV_MAX_DIM {
                return Err(BoundError::TooLarge {
                    dim,
                    max: LYAPUNOV_MAX_DIM,
                });
            }
            let x = solve_lyapunov(&zk, &DMatrix::identity(dim, dim))?;
            sym(&x)
        }
    };
    let (p_min, p_max) = min_max_eig_sym(&sym(&p_big));
    if !positive(p_min) {
        return Err(BoundError::NotPositiveDefinite {
            what: "Lyapunov matrix",
            min_eigenvalue: p_min,
        });
    }
    let pzk = &p_big * &zk;
    let (c0, _) = min_max_eig_sym(&sym(&pzk));
    if !positive(c0) {
        return Err(BoundError::NotPositiveDefinite {
            what: "sym(P Z K_g)",
            min_eigenvalue: c0,
        });
    }
    let c1 = sigma_max(&(&p_big * (&z_a + &zk * &z_lambda)));
    let c2 = sigma_max(&(&p_big * (&z_lambda + &zk * &z)));
    let c3 = sigma_max(&(&pzk * &z_lambda));
    let rho = (c1 * inp.mu1_bound_m
        + c2 * inp.mu2_bound_mps
        + c3 * (n_agents as f64).sqrt() * inp.mu0_bound_m)
        / c0;
    let r_ult = rho * (p_max / p_min).sqrt();
    let e_ult_m = r_ult / inp.lambda_per_s;
    let m_inv = inp
        .m
        .clone()
        .try_inverse()
        .ok_or(BoundError::Singular { what: "M = L + G" })?;
    let delta_ult_m = sigma_max(&m_inv) * e_ult_m;
    Ok(BoundReport {
        c0,
        c1,
        c2,
        c3,
        rho,
        r_ult,
        e_ult_m,
        delta_ult_m,
        p_big,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(a: &[f64], g: &[f64]) -> DMatrix<f64> {
        let a = DMatrix::from_row_slice(3, 3, a);
        let mut m = -a.clone();
        for i in 0..3 {
            m[(i, i)] += a.row(i).sum() + g[i];
        }
        m
    }

    fn exp1() -> DMatrix<f64> {
        exp(&[0., 0., 2., 0., 0., 3., 2., 3., 0.], &[0., 3., 0.])
    }
    fn exp2() -> DMatrix<f64> {
        exp(&[0., 2., 2., 2., 0., 3., 2., 3., 0.], &[0., 3., 0.])
    }
    fn exp3() -> DMatrix<f64> {
        exp(&[0., 1., 1., 1., 0., 1., 1., 1., 0.], &[1., 1., 1.])
    }

    fn sorted_eigs(m: &DMatrix<f64>) -> Vec<f64> {
        let mut e: Vec<f64> = SymmetricEigen::new(m.clone())
            .eigenvalues
            .iter()
            .copied()
            .collect();
        e.sort_by(f64::total_cmp);
        e
    }

    #[test]
    fn paper_graphs_match_listed_eigenvalues() {
        // controller-math §9 lists eig(L+G): exp1 {0.56, 3.64, 8.80}, exp2 {0.77, 6.29, 9.94},
        // exp3 {1, 4, 4}. exp3: L + G = 4I − J (J all ones) → eigenvalues 4 − 3 = 1 and 4, 4.
        let cases = [
            (exp1(), [0.56, 3.64, 8.80]),
            (exp2(), [0.77, 6.29, 9.94]),
            (exp3(), [1.0, 4.0, 4.0]),
        ];
        for (m, want) in cases {
            let got = sorted_eigs(&m);
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 0.01, "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn lemma1_exp3_is_identity_weights() {
        // M 1 = (4 − 3)·1 = 1 → q = 1, W = I, Q_L = 2M, λ_min = 2·1 = 2.
        let r = lemma1(&exp3()).unwrap();
        assert!(r.q.iter().all(|&v| (v - 1.0).abs() < 1e-12));
        assert!((r.min_eigenvalue - 2.0).abs() < 1e-9);
    }

    #[test]
    fn lemma1_holds_for_exp1_and_exp2() {
        for m in [exp1(), exp2()] {
            let r = lemma1(&m).unwrap();
            assert!(r.q.iter().all(|&v| v > 0.0));
            assert!(r.min_eigenvalue > 0.0);
            // Q_L = W M + Mᵀ W
            let ql = &r.w * &m + m.transpose() * &r.w;
            assert!((ql - &r.q_l).amax() < 1e-12);
        }
    }

    #[test]
    fn lemma1_names_the_failure() {
        // Leader unseen: G = 0 → M = L is singular.
        let l = exp(&[0., 1., 1., 1., 0., 1., 1., 1., 0.], &[0., 0., 0.]);
        assert_eq!(lemma1(&l), Err(BoundError::Singular { what: "M = L + G" }));
        // A matrix with a negative q: M = [[1, 2], [0, 1]] → q = M⁻¹1 = (−1, 1).
        let m = DMatrix::from_row_slice(2, 2, &[1., 2., 0., 1.]);
        assert!(matches!(
            lemma1(&m),
            Err(BoundError::NonPositiveQ { index: 0, .. })
        ));
        let m = DMatrix::from_row_slice(2, 3, &[1., 2., 0., 1., 0., 0.]);
        assert!(matches!(lemma1(&m), Err(BoundError::NotSquare { .. })));
        // Disconnected agent 1 with no pinning: M = [[1,0],[0,0]] → singular.
        let m = DMatrix::from_row_slice(2, 2, &[1., 0., 0., 0.]);
        assert!(matches!(lemma1(&m), Err(BoundError::Singular { .. })));
    }

    #[test]
    fn riccati_default_gain() {
        // Q = 0.16 I, R = I → P = √0.16 I = 0.4 I, K = R⁻¹P = 0.4 I.
        let (p, k) = riccati_gain(&(Matrix2::identity() * 0.16), &Matrix2::identity()).unwrap();
        assert!((p - Matrix2::identity() * 0.4).amax() < 1e-12);
        assert!((k - Matrix2::identity() * 0.4).amax() < 1e-12);
    }

    #[test]
    fn riccati_general_solves_care() {
        // Scalar check: Q = diag(4, 9), R = diag(1, 4) → P = diag(√(1·4), √(4·9)) = diag(2, 6),
        // K = diag(2, 1.5). And for a non-diagonal pair, Q − P R⁻¹ P = 0 and P is SPD.
        let (p, k) = riccati_gain(
            &Matrix2::new(4.0, 0.0, 0.0, 9.0),
            &Matrix2::new(1.0, 0.0, 0.0, 4.0),
        )
        .unwrap();
        assert!((p - Matrix2::new(2.0, 0.0, 0.0, 6.0)).amax() < 1e-12);
        assert!((k - Matrix2::new(2.0, 0.0, 0.0, 1.5)).amax() < 1e-12);
        let q = Matrix2::new(2.0, 0.5, 0.5, 1.0);
        let r = Matrix2::new(1.5, -0.3, -0.3, 0.7);
        let (p, k) = riccati_gain(&q, &r).unwrap();
        let rinv = r.try_inverse().unwrap();
        assert!((q - p * rinv * p).amax() < 1e-12);
        assert!((k - rinv * p).amax() < 1e-12);
        assert!(p.symmetric_eigenvalues().min() > 0.0);
        assert!(matches!(
            riccati_gain(&Matrix2::new(1.0, 0.0, 0.0, -1.0), &r),
            Err(BoundError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            riccati_gain(&q, &Matrix2::new(1.0, 0.2, 0.0, 1.0)),
            Err(BoundError::NotSymmetric { .. })
        ));
    }

    fn exp3_inputs(choice: LyapunovChoice) -> BoundInputs {
        let sqrt6 = 6f64.sqrt();
        BoundInputs {
            m: exp3(),
            q_ric: Matrix2::identity() * 0.16,
            r_ric: Matrix2::identity(),
            lambda_per_s: 1.0,
            drift: Matrix2::zeros(),
            mu1_bound_m: 3.0 * 0.005 * sqrt6,
            mu2_bound_mps: 3.0 * 0.02 * sqrt6,
            mu0_bound_m: 0.0,
            choice,
        }
    }

    #[test]
    fn worked_example_exp3() {
        // controller-math §8: W = I, P = K = 0.4 I → 𝒫 Z K_g = 0.16 M ⊗ I:
        //   c0 = 0.16 λ_min(M) = 0.16;
        //   c1 = σ̄(0.4·0.4·λ M²) = 0.16·16 = 2.56;
        //   c2 = σ̄(0.4 λ M + 0.16 M²) = 0.4·4 + 0.16·16 = 4.16 (at μ = 4);
        //   c3 = c1 (no drift) = 2.56;
        //   μ1B = 3·0.005·√6 = 0.03674, μ2B = 3·0.02·√6 = 0.14697;
        //   ρ = (2.56·0.03674 + 4.16·0.14697)/0.16 = (0.09406 + 0.61140)/0.16 = 4.409.
        let r = uub_bound(&exp3_inputs(LyapunovChoice::Lemma1)).unwrap();
        assert!((r.c0 - 0.16).abs() < 1e-9, "c0 {}", r.c0);
        assert!((r.c1 - 2.56).abs() < 1e-9, "c1 {}", r.c1);
        assert!((r.c2 - 4.16).abs() < 1e-9, "c2 {}", r.c2);
        assert!((r.c3 - 2.56).abs() < 1e-9, "c3 {}", r.c3);
        assert!((r.rho - 4.41).abs() < 0.005, "rho {}", r.rho);
        // 𝒫 = 0.4 I → condition 1 → r_ult = ρ; e_ult = ρ/λ; ‖M⁻¹‖ = 1/λ_min(M) = 1.
        assert!((r.r_ult - r.rho).abs() < 1e-9);
        assert!((r.e_ult_m - r.rho).abs() < 1e-9);
        assert!((r.delta_ult_m - r.rho).abs() < 1e-9);
    }

    #[test]
    fn lyapunov_choice_gives_half() {
        // (Z K_g)ᵀ 𝒫 + 𝒫 Z K_g = I → sym(𝒫 Z K_g) = I/2 → c0 = ½.
        for m in [exp1(), exp2(), exp3()] {
            let mut inp = exp3_inputs(LyapunovChoice::Lyapunov);
            inp.m = m;
            let r = uub_bound(&inp).unwrap();
            assert!((r.c0 - 0.5).abs() < 1e-9, "c0 {}", r.c0);
            assert!(r.rho.is_finite() && r.rho > 0.0);
            assert!(r.r_ult >= r.rho);
        }
    }

    #[test]
    fn drift_enters_c1_only() {
        // Z^A = M ⊗ A adds to c1's matrix only.
        let mut inp = exp3_inputs(LyapunovChoice::Lemma1);
        let base = uub_bound(&inp).unwrap();
        inp.drift = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let r = uub_bound(&inp).unwrap();
        assert!(r.c1 > base.c1);
        assert_eq!(r.c2, base.c2);
        assert_eq!(r.c0, base.c0);
        inp.lambda_per_s = -1.0;
        assert!(matches!(
            uub_bound(&inp),
            Err(BoundError::OutOfRange { .. })
        ));
    }

    #[test]
    fn lyapunov_size_limit() {
        let mut inp = exp3_inputs(LyapunovChoice::Lyapunov);
        inp.m = DMatrix::identity(21, 21);
        assert_eq!(
            uub_bound(&inp),
            Err(BoundError::TooLarge { dim: 42, max: 40 })
        );
    }
}
