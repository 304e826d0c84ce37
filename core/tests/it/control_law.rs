//! Numerical checks of the closed-loop identities of controller-math §4 on a double-integrator
//! loop built from the per-agent law functions: with equal λ, ṙ = −((L+G)⊗K) r; with unequal
//! λ_i, ṙ = −((L+G)⊗K) r + ([(L+G), Λ]⊗I) ẋ. ṙ is taken by a central finite difference.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use flockd_core::control::law::{control, sliding, ErrorAcc, Leader};
use flockd_core::control::{riccati_gain, GraphSpec};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

fn exp1() -> GraphSpec {
    let a = DMatrix::from_row_slice(3, 3, &[0., 0., 2., 0., 0., 3., 2., 3., 0.]);
    let offsets = vec![
        Vector2::new(-0.5, 0.5),
        Vector2::new(0.5, 0.5),
        Vector2::new(-0.5, -0.5),
    ];
    GraphSpec::from_adjacency(&a, vec![0., 3., 0.], offsets, Vector2::new(0.2, -0.1)).unwrap()
}

/// Stacked r and u for positions x and velocities v (agent-major, n = 2).
fn r_and_u(
    g: &GraphSpec,
    k: &Matrix2<f64>,
    lambdas: &[f64],
    x: &[Vector2<f64>],
    v: &[Vector2<f64>],
) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    let n = g.len();
    let leader = Leader::fixed(g.leader_m());
    let xa: Vec<_> = (0..n).map(|i| x[i] - g.offsets_m()[i]).collect();
    let mut rs = Vec::new();
    let mut us = Vec::new();
    for i in 0..n {
        let mut acc = ErrorAcc::default();
        for e in g.edges().iter().filter(|e| e.i == i) {
            acc.add_neighbour(e.weight, xa[i], v[i], xa[e.j], v[e.j]);
        }
        acc.add_leader(g.pinning()[i], xa[i], v[i], &leader);
        let r = sliding(&acc, lambdas[i]);
        rs.push(r);
        us.push(control(k, r, lambdas[i], v[i], &leader));
    }
    (rs, us)
}

fn stack(v: &[Vector2<f64>]) -> DVector<f64> {
    DVector::from_iterator(v.len() * 2, v.iter().flat_map(|p| [p.x, p.y]))
}

fn mat2(m: &Matrix2<f64>) -> DMatrix<f64> {
    DMatrix::from_iterator(2, 2, m.iter().copied())
}

/// ṙ at (x, v) by central differences along the exact double-integrator flow with u held.
fn r_dot_fd(
    g: &GraphSpec,
    k: &Matrix2<f64>,
    lambdas: &[f64],
    x: &[Vector2<f64>],
    v: &[Vector2<f64>],
) -> DVector<f64> {
    let h = 1e-5;
    let (_, u) = r_and_u(g, k, lambdas, x, v);
    let flow = |s: f64| {
        let xs: Vec<_> = (0..x.len())
            .map(|i| x[i] + v[i] * s + u[i] * (0.5 * s * s))
            .collect();
        let vs: Vec<_> = (0..x.len()).map(|i| v[i] + u[i] * s).collect();
        stack(&r_and_u(g, k, lambdas, &xs, &vs).0)
    };
    (flow(h) - flow(-h)) / (2.0 * h)
}

fn state() -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    let x = vec![
        Vector2::new(0.3, 1.1),
        Vector2::new(-0.7, 0.4),
        Vector2::new(0.9, -0.8),
    ];
    let v = vec![
        Vector2::new(0.2, -0.1),
        Vector2::new(-0.4, 0.3),
        Vector2::new(0.05, 0.6),
    ];
    (x, v)
}

#[test]
fn equal_lambda_sliding_dynamics() {
    // A non-diagonal K from (49): Q = [[2, .5], [.5, 1]], R = [[1.5, −.3], [−.3, .7]].
    let (_, k) = riccati_gain(
        &Matrix2::new(2.0, 0.5, 0.5, 1.0),
        &Matrix2::new(1.5, -0.3, -0.3, 0.7),
    )
    .unwrap();
    let g = exp1();
    let lambdas = [1.0; 3];
    let (x, v) = state();
    let (r, _) = r_and_u(&g, &k, &lambdas, &x, &v);
    let want = -(g.l_plus_g().kronecker(&mat2(&k))) * stack(&r);
    let got = r_dot_fd(&g, &k, &lambdas, &x, &v);
    assert!((&got - &want).amax() < 1e-6, "got {got}, want {want}");
    // And r is nonzero, so the check is not vacuous.
    assert!(stack(&r).amax() > 0.1);
}

#[test]
fn unequal_lambda_commutator_term() {
    let k = Matrix2::identity() * 0.4;
    let g = exp1();
    let lambdas = [0.5, 1.0, 2.0];
    let (x, v) = state();
    let (r, _) = r_and_u(&g, &k, &lambdas, &x, &v);
    let m = g.l_plus_g();
    let lam = DMatrix::from_diagonal(&DVector::from_row_slice(&lambdas));
    let comm = &m * &lam - &lam * &m;
    let i2 = DMatrix::<f64>::identity(2, 2);
    let want = -(m.kronecker(&mat2(&k))) * stack(&r) + comm.kronecker(&i2) * stack(&v);
    let got = r_dot_fd(&g, &k, &lambdas, &x, &v);
    assert!((&got - &want).amax() < 1e-6, "got {got}, want {want}");
    // The commutator term is really there: without it the identity fails.
    let without = -(m.kronecker(&mat2(&k))) * stack(&r);
    assert!((&got - &without).amax() > 0.1);
}

#[test]
fn global_error_form() {
    // e = −((L+G)⊗I)(x^a − 1⊗x_0), ė = −((L+G)⊗I) ẋ (controller-math §4).
    let g = exp1();
    let (x, v) = state();
    let n = g.len();
    let xa: Vec<_> = (0..n).map(|i| x[i] - g.offsets_m()[i]).collect();
    let leader = Leader::fixed(g.leader_m());
    let mut es = Vec::new();
    let mut eds = Vec::new();
    for i in 0..n {
        let mut acc = ErrorAcc::default();
        for e in g.edges().iter().filter(|e| e.i == i) {
            acc.add_neighbour(e.weight, xa[i], v[i], xa[e.j], v[e.j]);
        }
        acc.add_leader(g.pinning()[i], xa[i], v[i], &leader);
        es.push(acc.e);
        eds.push(acc.e_dot);
    }
    let z = g.l_plus_g().kronecker(&DMatrix::<f64>::identity(2, 2));
    let delta: Vec<_> = xa.iter().map(|p| p - g.leader_m()).collect();
    assert!((stack(&es) + &z * stack(&delta)).amax() < 1e-12);
    assert!((stack(&eds) + &z * stack(&v)).amax() < 1e-12);
}
