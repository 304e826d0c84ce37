//! Step 3 for every edge: trust τ_ij (59) from the neighbourhood means and the d_ij update (60).
//! Two passes over one block of rows (UAVs) at a time: [`TrustPass::measure`] walks the block's
//! CSR rows (the means m_i, the squared distances ‖xa_j − m_i‖² and which edges have both ends
//! usable), then [`TrustPass::apply`] runs one branch-free loop over the block's edges, so its
//! square root and division are vectorised, and writes the tick record's copy of τ and d in the
//! same loop. The scratch holds one block, so it stays in the L1 cache between the two passes.
//! Same arithmetic, in the same order, as [`trust_tau`](super::law::trust_tau) and
//! [`trust_update`](super::law::trust_update) per edge.

use std::ops::Range;

use nalgebra::Vector2;

use super::graph::Csr;
use super::law::{trust_tau_sq, TrustStep};

/// One UAV's alias xa_i = x_i − Δ_i, velocity ẋ_i in the plane and whether its neighbours may use
/// them, as the tick uses them: side by side, so one bounds check and mostly one cache line per
/// neighbour.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Kin {
    /// xa_i \[m\].
    pub xa: Vector2<f64>,
    /// ẋ_i \[m/s\].
    pub vel: Vector2<f64>,
    /// Usable this tick: Fresh or Holding (not Lost).
    pub usable: bool,
}

/// Per-edge τ_ij and d_ij (CSR order), as the state or the record holds them.
pub(super) struct EdgeTrust<'a> {
    /// τ_ij per edge.
    pub tau: &'a mut [f64],
    /// d_ij per edge.
    pub d: &'a mut [f64],
}

/// Scratch of the trust update for one block of rows, one entry per edge of the block
/// (allocated once for the largest block, overwritten each block).
#[derive(Debug, Clone)]
pub(super) struct TrustPass {
    /// ‖xa_j − m_i‖² \[m²\] (stale where not `live`), indexed from the block's first edge.
    dist_sq_m2: Vec<f64>,
    /// Both ends usable this tick (neither is Lost).
    live: Vec<bool>,
}

impl TrustPass {
    /// Scratch for blocks of at most `edges` edges.
    pub fn new(edges: usize) -> Self {
        TrustPass {
            dist_sq_m2: vec![0.0; edges],
            live: vec![false; edges],
        }
    }

    /// Pass 1, per UAV i of `rows`: m_i = mean of xa_i and its usable neighbours' aliases, and per
    /// edge the squared distance of xa_j from it. Only usable aliases ([`Kin::usable`]) count;
    /// the rows of UAVs that are not usable are skipped.
    pub fn measure(&mut self, csr: &Csr, rows: Range<usize>, kin: &[Kin]) {
        // The block's scratch, row after row.
        let mut dists_rest: &mut [f64] = &mut self.dist_sq_m2;
        let mut lives_rest: &mut [bool] = &mut self.live;
        for i in rows {
            let Some(cols) = csr.col.get(csr.row(i)) else {
                return;
            };
            let (Some((dists, d_rest)), Some((lives, l_rest))) = (
                std::mem::take(&mut dists_rest).split_at_mut_checked(cols.len()),
                std::mem::take(&mut lives_rest).split_at_mut_checked(cols.len()),
            ) else {
                return;
            };
            (dists_rest, lives_rest) = (d_rest, l_rest);
            let Some(&Kin {
                xa: xa_i,
                usable: true,
                ..
            }) = kin.get(i)
            else {
                lives.fill(false);
                continue;
            };
            let mut sum = xa_i;
            // Counted as an integer (exact, as the float count was): no float-add chain.
            let mut count = 1u32;
            for &j in cols {
                if let Some(k) = kin.get(j).filter(|k| k.usable) {
                    sum += k.xa;
                    count += 1;
                }
            }
            let mean = sum / f64::from(count);
            // Every in-range edge gets a distance (unused where not live): no branch on usable.
            for ((&j, dist), live) in cols.iter().zip(dists).zip(lives) {
                *live = match kin.get(j) {
                    Some(k) => {
                        *dist = (k.xa - mean).norm_squared();
                        k.usable
                    }
                    None => false,
                };
            }
        }
    }

    /// Pass 2, per edge of the block last measured (`theta_m`, `state` and `record`: that
    /// block's edges): the live edges get τ_ij and the stepped d_ij; every edge's values are
    /// copied into `record`.
    pub fn apply(
        &self,
        theta_m: &[f64],
        step: TrustStep,
        state: EdgeTrust<'_>,
        record: EdgeTrust<'_>,
    ) {
        // One loop per discretisation, so the step's formula is fixed inside the loop.
        match step {
            TrustStep::ForwardEuler { eta_dt } => {
                self.apply_with(theta_m, state, record, |d, tau| {
                    TrustStep::ForwardEuler { eta_dt }.apply(d, tau)
                })
            }
            TrustStep::ExactZoh { decay } => self.apply_with(theta_m, state, record, |d, tau| {
                TrustStep::ExactZoh { decay }.apply(d, tau)
            }),
        }
    }

    /// Two simple loops rather than one: each vectorises (a single seven-slice loop did not).
    #[inline(always)]
    fn apply_with(
        &self,
        theta_m: &[f64],
        state: EdgeTrust<'_>,
        record: EdgeTrust<'_>,
        step: impl Fn(f64, f64) -> f64,
    ) {
        let edges = state.tau.iter_mut().zip(&self.dist_sq_m2).zip(theta_m);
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
