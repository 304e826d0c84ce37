//! Step 3 for every edge: trust τ_ij (59) from the neighbourhood means and the d_ij update (60).
//! Two passes: [`TrustPass::measure`] walks the CSR rows (the means m_i, the squared distances
//! ‖xa_j − m_i‖² and which edges have both ends usable), then [`TrustPass::apply`] runs one
//! branch-free loop over all edges, so its square root and division are vectorised, and writes the
//! tick record's copy of τ and d in the same loop. Same arithmetic, in the same order, as
//! [`trust_tau`](super::law::trust_tau) and [`trust_update`](super::law::trust_update) per edge.

use nalgebra::Vector2;

use super::graph::Csr;
use super::law::{trust_tau_sq, TrustStep};

/// Per-edge τ_ij and d_ij (CSR order), as the state or the record holds them.
pub(super) struct EdgeTrust<'a> {
    /// τ_ij per edge.
    pub tau: &'a mut [f64],
    /// d_ij per edge.
    pub d: &'a mut [f64],
}

/// Scratch of the trust update, one entry per edge (allocated once, overwritten each tick).
#[derive(Debug, Clone)]
pub(super) struct TrustPass {
    /// ‖xa_j − m_i‖² \[m²\] (stale where not `live`).
    dist_sq_m2: Vec<f64>,
    /// Both ends usable this tick (neither is Lost).
    live: Vec<bool>,
}

impl TrustPass {
    /// Scratch for `edges` edges.
    pub fn new(edges: usize) -> Self {
        TrustPass {
            dist_sq_m2: vec![0.0; edges],
            live: vec![false; edges],
        }
    }

    /// Pass 1, per UAV i: m_i = mean of xa_i and its usable neighbours' aliases, and per edge the
    /// squared distance of xa_j from it. `usable(j)`: UAV j's alias may be used this tick (it is
    /// not Lost); the rows of UAVs that are not usable are skipped.
    pub fn measure(&mut self, csr: &Csr, xa: &[Vector2<f64>], usable: impl Fn(usize) -> bool) {
        for (i, &xa_i) in xa.iter().enumerate() {
            let row = csr.row(i);
            let (Some(cols), Some(dists), Some(lives)) = (
                csr.col.get(row.clone()),
                self.dist_sq_m2.get_mut(row.clone()),
                self.live.get_mut(row),
            ) else {
                continue;
            };
            if !usable(i) {
                lives.fill(false);
                continue;
            }
            let mut sum = xa_i;
            let mut count = 1.0;
            for &j in cols {
                if let (true, Some(x)) = (usable(j), xa.get(j)) {
                    sum += x;
                    count += 1.0;
                }
            }
            let mean = sum / count;
            for ((&j, dist), live) in cols.iter().zip(dists).zip(lives) {
                *live = match xa.get(j) {
                    Some(&x) if usable(j) => {
                        *dist = (x - mean).norm_squared();
                        true
                    }
                    _ => false,
                };
            }
        }
    }

    /// Pass 2, per edge: the live edges get τ_ij and the stepped d_ij; every edge's values are
    /// copied into `record`.
    pub fn apply(&self, csr: &Csr, step: TrustStep, state: EdgeTrust<'_>, record: EdgeTrust<'_>) {
        // One loop per discretisation, so the step's formula is fixed inside the loop.
        match step {
            TrustStep::ForwardEuler { eta_dt } => self.apply_with(csr, state, record, |d, tau| {
                TrustStep::ForwardEuler { eta_dt }.apply(d, tau)
            }),
            TrustStep::ExactZoh { decay } => self.apply_with(csr, state, record, |d, tau| {
                TrustStep::ExactZoh { decay }.apply(d, tau)
            }),
        }
    }

    /// Two simple loops rather than one: each vectorises (a single seven-slice loop did not).
    #[inline(always)]
    fn apply_with(
        &self,
        csr: &Csr,
        state: EdgeTrust<'_>,
        record: EdgeTrust<'_>,
        step: impl Fn(f64, f64) -> f64,
    ) {
        let edges = state.tau.iter_mut().zip(&self.dist_sq_m2).zip(&csr.theta_m);
        for (((tau, &dist_sq), &theta), &live) in edges.zip(&self.live) {
            let new_tau = trust_tau_sq(theta, dist_sq);
            // Selects, not branches: the loop stays vectorisable.
            *tau = if live { new_tau } else { *tau };
        }
        let edges = state.d.iter_mut().zip(&*state.tau).zip(&self.live);
        let records = record.tau.iter_mut().zip(record.d.iter_mut());
        for (((d, &tau), &live), (rec_tau, rec_d)) in edges.zip(records) {
            let new_d = step(*d, tau);
            *d = if live { new_d } else { *d };
            *rec_tau = tau;
            *rec_d = *d;
        }
    }
}
