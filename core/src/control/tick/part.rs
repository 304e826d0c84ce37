//! The Consensus tick's per-block passes over one contiguous part of the UAVs: what the part
//! writes ([`Part`]: its rows' and edges' slices of the tick's and the state's vectors) apart
//! from what every part reads ([`Shared`]), so two parts can run at once on two threads through
//! a [`Fork`] (the runtime's; the core starts no thread). Each row reads only its neighbours'
//! aliases (set before) and writes only its own entries, so any split gives the same bits as
//! one pass.

use std::ops::Range;

use super::{GoToRamp, Kin, TickConfig, UavMeasurement, UavRecord, UavStatus, BLOCK_UAVS};
use crate::control::command::{AltitudeHold, Command};
use crate::control::graph::Csr;
use crate::control::law::{ErrorAcc, Leader, TrustStep};
use crate::control::params::UavThrust;
use crate::control::trust::{EdgeTrust, TrustPass};

/// Runs two tasks, on two threads or one after the other. The runtime provides a thread pool;
/// [`Tick::set_fork`](super::Tick::set_fork) hands it to the tick.
pub trait Fork: Send + Sync + std::fmt::Debug {
    /// Run `a` and `b` and return when both are done.
    fn join(&self, a: &mut (dyn FnMut() + Send), b: &mut (dyn FnMut() + Send));
}

/// A rayon pool runs the two tasks on its threads (the caller waits).
impl Fork for rayon::ThreadPool {
    fn join(&self, a: &mut (dyn FnMut() + Send), b: &mut (dyn FnMut() + Send)) {
        rayon::ThreadPool::join(self, a, b);
    }
}

/// A part's slice of a per-edge vector for the CSR edges `edges`, its first edge `edge0`.
fn local_edges(edge0: usize, edges: &Range<usize>) -> Range<usize> {
    edges.start.saturating_sub(edge0)..edges.end.saturating_sub(edge0)
}

/// What every part reads.
pub(super) struct Shared<'a> {
    pub cfg: &'a TickConfig,
    pub csr: &'a Csr,
    pub kin: &'a [Kin],
    pub status: &'a [UavStatus],
    pub thrusts: &'a [UavThrust],
    pub pinning: &'a [f64],
    pub meas: &'a [UavMeasurement],
    pub goto: &'a [Option<GoToRamp>],
    pub any_goto: bool,
    pub dt: f64,
    pub leader: Leader,
    /// Also fly (the fast path: not landing, no go-to).
    pub fly: bool,
}

/// The rows `rows` (and their edges, from `edge0`) of everything the passes write; each slice
/// starts at the part's first row (or edge).
pub(super) struct Part<'a> {
    pub rows: Range<usize>,
    pub edge0: usize,
    pub scratch: &'a mut TrustPass,
    pub tau: &'a mut [f64],
    pub d: &'a mut [f64],
    pub rec_tau: &'a mut [f64],
    pub rec_d: &'a mut [f64],
    pub acc: &'a mut [Option<ErrorAcc>],
    pub cmds: &'a mut [Command],
    pub recs: &'a mut [UavRecord],
    pub a_z: &'a mut [Option<f64>],
    pub lasts: &'a mut [Command],
    pub alts: &'a mut [AltitudeHold],
    pub restings: &'a mut [u32],
}

impl<'a> Part<'a> {
    /// Split at row `mid` (edge `edge_mid`, the first of row `mid`); the second part uses
    /// `scratch`. `(self, None)` if `mid` is not inside.
    pub fn split(
        self,
        mid: usize,
        edge_mid: usize,
        scratch: &'a mut TrustPass,
    ) -> (Part<'a>, Option<Part<'a>>) {
        let (Some(r), Some(e)) = (
            mid.checked_sub(self.rows.start)
                .filter(|_| mid < self.rows.end),
            edge_mid
                .checked_sub(self.edge0)
                .filter(|&e| e <= self.d.len()),
        ) else {
            return (self, None);
        };
        // Every slice long enough, so no split below can panic.
        let edges_ok = [self.tau.len(), self.rec_tau.len(), self.rec_d.len()]
            .iter()
            .all(|&len| e <= len);
        let rows_ok = [
            self.acc.len(),
            self.cmds.len(),
            self.recs.len(),
            self.a_z.len(),
            self.lasts.len(),
            self.alts.len(),
            self.restings.len(),
        ]
        .iter()
        .all(|&len| r <= len);
        if !(edges_ok && rows_ok) {
            return (self, None);
        }
        let (tau, tau2) = self.tau.split_at_mut(e);
        let (d, d2) = self.d.split_at_mut(e);
        let (rec_tau, rec_tau2) = self.rec_tau.split_at_mut(e);
        let (rec_d, rec_d2) = self.rec_d.split_at_mut(e);
        let (acc, acc2) = self.acc.split_at_mut(r);
        let (cmds, cmds2) = self.cmds.split_at_mut(r);
        let (recs, recs2) = self.recs.split_at_mut(r);
        let (a_z, a_z2) = self.a_z.split_at_mut(r);
        let (lasts, lasts2) = self.lasts.split_at_mut(r);
        let (alts, alts2) = self.alts.split_at_mut(r);
        let (restings, restings2) = self.restings.split_at_mut(r);
        let first = Part {
            rows: self.rows.start..mid,
            edge0: self.edge0,
            scratch: self.scratch,
            tau,
            d,
            rec_tau,
            rec_d,
            acc,
            cmds,
            recs,
            a_z,
            lasts,
            alts,
            restings,
        };
        let second = Part {
            rows: mid..self.rows.end,
            edge0: edge_mid,
            scratch,
            tau: tau2,
            d: d2,
            rec_tau: rec_tau2,
            rec_d: rec_d2,
            acc: acc2,
            cmds: cmds2,
            recs: recs2,
            a_z: a_z2,
            lasts: lasts2,
            alts: alts2,
            restings: restings2,
        };
        (first, Some(second))
    }

    /// Every block of the part: trust, the neighbour sums, then (fast path) the flight passes.
    pub fn run(&mut self, sh: &Shared<'_>) {
        let mut lo = self.rows.start;
        while lo < self.rows.end {
            let rows = lo..(lo + BLOCK_UAVS).min(self.rows.end);
            lo = rows.end;
            if sh.cfg.trust.enabled {
                self.update_trust(sh, rows.clone());
            }
            self.consensus_sums(sh, rows.clone());
            if sh.fly {
                self.fly_consensus(sh, rows);
            }
        }
    }

    /// This part's slice of a per-UAV vector for `rows`.
    pub fn local(&self, rows: &Range<usize>) -> Range<usize> {
        rows.start.saturating_sub(self.rows.start)..rows.end.saturating_sub(self.rows.start)
    }

    /// Trust (Step 3) for `rows` (one block at most): τ_ij from the neighbourhood means, then
    /// d_ij, also into the record.
    fn update_trust(&mut self, sh: &Shared<'_>, rows: Range<usize>) {
        if rows.is_empty() {
            return;
        }
        let tp = &sh.cfg.trust;
        let step = TrustStep::new(tp.eta_per_s, sh.dt, tp.discretisation);
        self.scratch.measure(sh.csr, rows.clone(), sh.kin);
        let edges = sh.csr.row(rows.start).start..sh.csr.row(rows.end - 1).end;
        let local = local_edges(self.edge0, &edges);
        let (Some(theta), Some(tau), Some(d), Some(rec_tau), Some(rec_d)) = (
            sh.csr.theta_m.get(edges),
            self.tau.get_mut(local.clone()),
            self.d.get_mut(local.clone()),
            self.rec_tau.get_mut(local.clone()),
            self.rec_d.get_mut(local),
        ) else {
            return;
        };
        self.scratch.apply(
            theta,
            step,
            EdgeTrust { tau, d },
            EdgeTrust {
                tau: rec_tau,
                d: rec_d,
            },
        );
    }

    /// The consensus law's sums (18)/(19) for every Fresh UAV of `rows`: w_ij = d_ij a_ij (a_ij
    /// without trust) over its usable neighbours that are not on a go-to, plus the leader term.
    fn consensus_sums(&mut self, sh: &Shared<'_>, rows: Range<usize>) {
        // One loop per case, so the inner loop tests neither flag.
        match (sh.cfg.trust.enabled, sh.any_goto) {
            (true, false) => self.consensus_sums_with::<true, false>(sh, rows),
            (true, true) => self.consensus_sums_with::<true, true>(sh, rows),
            (false, false) => self.consensus_sums_with::<false, false>(sh, rows),
            (false, true) => self.consensus_sums_with::<false, true>(sh, rows),
        }
    }

    /// [`Self::consensus_sums`] with trust on or off (`TRUST`) and some UAV on a go-to or none
    /// (`GOTO`).
    #[inline(always)]
    fn consensus_sums_with<const TRUST: bool, const GOTO: bool>(
        &mut self,
        sh: &Shared<'_>,
        rows: Range<usize>,
    ) {
        let local = self.local(&rows);
        let edge0 = self.edge0;
        let Some(slots) = self.acc.get_mut(local) else {
            return;
        };
        for (i, slot) in rows.zip(slots) {
            *slot = None;
            let (
                Some(UavStatus::Fresh),
                Some(&Kin {
                    xa: xa_i, vel: v_i, ..
                }),
            ) = (sh.status.get(i), sh.kin.get(i))
            else {
                continue;
            };
            let row = sh.csr.row(i);
            let local = local_edges(edge0, &row);
            let (Some(cols), Some(ws), Some(ds)) = (
                sh.csr.col.get(row.clone()),
                sh.csr.weight.get(row),
                self.d.get(local),
            ) else {
                continue;
            };
            let mut acc = ErrorAcc::default();
            for ((&j, &a), &d) in cols.iter().zip(ws).zip(ds) {
                // A neighbour on a go-to has left the formation: it is not followed.
                if GOTO && sh.goto.get(j).is_some_and(Option::is_some) {
                    continue;
                }
                if let Some(&Kin {
                    xa: xa_j,
                    vel: v_j,
                    usable: true,
                }) = sh.kin.get(j)
                {
                    let w = if TRUST { d * a } else { a };
                    acc.add_neighbour(w, xa_i, v_i, xa_j, v_j);
                }
            }
            acc.add_leader(
                sh.pinning.get(i).copied().unwrap_or(0.0),
                xa_i,
                v_i,
                &sh.leader,
            );
            *slot = Some(acc);
        }
    }
}
