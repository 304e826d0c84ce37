//! The communication graph: a validated [`GraphSpec`] (weights a_ij, pinning gains g_i, formation
//! offsets Δ_i, static leader x_0) and its compressed-sparse-row form [`Csr`] used per tick.
//!
//! Convention (controller-math §0): a_ij ≥ 0 is the weight with which agent i uses agent j's
//! information; row i is the sink, column j the source.

use nalgebra::{DMatrix, Vector2};

use super::params::{finite, non_negative, ParamError};

/// One directed edge: agent `i` uses agent `j` with weight `a_ij`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Sink (the agent using the information).
    pub i: usize,
    /// Source (the agent providing it).
    pub j: usize,
    /// Weight a_ij > 0.
    pub weight: f64,
}

/// A validated graph and formation: N agents, edges, pinning gains, offsets and the static leader.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphSpec {
    n: usize,
    edges: Vec<Edge>,
    pinning: Vec<f64>,
    offsets_m: Vec<Vector2<f64>>,
    leader_m: Vector2<f64>,
}

impl GraphSpec {
    /// From a dense N×N adjacency matrix (zeros are non-edges).
    pub fn from_adjacency(
        adjacency: &DMatrix<f64>,
        pinning: Vec<f64>,
        offsets_m: Vec<Vector2<f64>>,
        leader_m: Vector2<f64>,
    ) -> Result<Self, ParamError> {
        if adjacency.nrows() != adjacency.ncols() {
            return Err(ParamError::NotSquare {
                field: "adjacency",
                rows: adjacency.nrows(),
                cols: adjacency.ncols(),
            });
        }
        let n = adjacency.nrows();
        let mut edges = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let w = adjacency.get((i, j)).copied().unwrap_or(0.0);
                if !w.is_finite() {
                    return Err(ParamError::NonFinite { field: "adjacency" });
                }
                if w < 0.0 {
                    return Err(ParamError::NegativeWeight {
                        row: i,
                        col: j,
                        value: w,
                    });
                }
                if w > 0.0 {
                    if i == j {
                        return Err(ParamError::SelfLoop { index: i });
                    }
                    edges.push(Edge { i, j, weight: w });
                }
            }
        }
        Self::from_edges(n, edges, pinning, offsets_m, leader_m)
    }

    /// From an edge list (any order; duplicates are summed). For large sparse graphs.
    pub fn from_edges(
        n: usize,
        mut edges: Vec<Edge>,
        pinning: Vec<f64>,
        offsets_m: Vec<Vector2<f64>>,
        leader_m: Vector2<f64>,
    ) -> Result<Self, ParamError> {
        if n == 0 {
            return Err(ParamError::Empty);
        }
        for (field, got) in [("pinning", pinning.len()), ("offsets_m", offsets_m.len())] {
            if got != n {
                return Err(ParamError::DimensionMismatch {
                    field,
                    expected: n,
                    got,
                });
            }
        }
        for e in &edges {
            if e.i >= n || e.j >= n {
                return Err(ParamError::DimensionMismatch {
                    field: "edges",
                    expected: n,
                    got: e.i.max(e.j) + 1,
                });
            }
            if e.i == e.j {
                return Err(ParamError::SelfLoop { index: e.i });
            }
            finite("edges", e.weight)?;
            if e.weight <= 0.0 {
                return Err(ParamError::NegativeWeight {
                    row: e.i,
                    col: e.j,
                    value: e.weight,
                });
            }
        }
        for &g in &pinning {
            non_negative("pinning", g)?;
        }
        if !pinning.iter().any(|&g| g > 0.0) {
            return Err(ParamError::NoPinning);
        }
        for o in &offsets_m {
            if !(o.x.is_finite() && o.y.is_finite()) {
                return Err(ParamError::NonFinite { field: "offsets_m" });
            }
        }
        if !(leader_m.x.is_finite() && leader_m.y.is_finite()) {
            return Err(ParamError::NonFinite { field: "leader_m" });
        }
        edges.sort_by_key(|e| (e.i, e.j));
        let mut merged: Vec<Edge> = Vec::with_capacity(edges.len());
        for e in edges {
            match merged.last_mut() {
                Some(last) if last.i == e.i && last.j == e.j => last.weight += e.weight,
                _ => merged.push(e),
            }
        }
        Ok(GraphSpec {
            n,
            edges: merged,
            pinning,
            offsets_m,
            leader_m,
        })
    }

    /// Number of agents N.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Never true: a graph has at least one agent.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Edges sorted by (i, j).
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// Pinning gains g_i.
    pub fn pinning(&self) -> &[f64] {
        &self.pinning
    }

    /// Formation offsets Δ_i \[m\] (x, y).
    pub fn offsets_m(&self) -> &[Vector2<f64>] {
        &self.offsets_m
    }

    /// Static leader position x_0 \[m\] (x, y).
    pub fn leader_m(&self) -> Vector2<f64> {
        self.leader_m
    }

    /// M = L + G as a dense matrix (for the bound and for tests; O(N²) memory).
    pub fn l_plus_g(&self) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.n, self.n);
        for e in &self.edges {
            if let Some(v) = m.get_mut((e.i, e.j)) {
                *v -= e.weight;
            }
            if let Some(v) = m.get_mut((e.i, e.i)) {
                *v += e.weight;
            }
        }
        for (i, &g) in self.pinning.iter().enumerate() {
            if let Some(v) = m.get_mut((i, i)) {
                *v += g;
            }
        }
        m
    }
}

/// The graph in compressed-sparse-row form: the neighbours of agent i are
/// `col[row_start[i]..row_start[i+1]]` with weights `weight[..]` and trust distances `theta_m[..]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Csr {
    /// Row offsets, length N + 1.
    pub row_start: Vec<usize>,
    /// Neighbour (source) index per edge.
    pub col: Vec<usize>,
    /// a_ij per edge.
    pub weight: Vec<f64>,
    /// θ_ij per edge \[m\].
    pub theta_m: Vec<f64>,
}

impl Csr {
    /// Builds the CSR form; `theta_m` is the default θ, `overrides` per-edge `(i, j, θ_ij)`
    /// (overrides naming a non-edge are ignored).
    pub fn new(spec: &GraphSpec, theta_m: f64, overrides: &[(usize, usize, f64)]) -> Self {
        let n = spec.len();
        let m = spec.edges().len();
        let mut row_start = vec![0usize; n + 1];
        let mut col = Vec::with_capacity(m);
        let mut weight = Vec::with_capacity(m);
        let mut theta = Vec::with_capacity(m);
        for e in spec.edges() {
            if let Some(rs) = row_start.get_mut(e.i + 1) {
                *rs += 1;
            }
            col.push(e.j);
            weight.push(e.weight);
            let th = overrides
                .iter()
                .rev()
                .find(|&&(i, j, _)| i == e.i && j == e.j)
                .map_or(theta_m, |&(_, _, t)| t);
            theta.push(th);
        }
        for k in 1..=n {
            let prev = row_start.get(k - 1).copied().unwrap_or(0);
            if let Some(rs) = row_start.get_mut(k) {
                *rs += prev;
            }
        }
        Csr {
            row_start,
            col,
            weight,
            theta_m: theta,
        }
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.col.len()
    }

    /// Edge index range of agent i's neighbours (empty for an out-of-range i).
    pub fn row(&self, i: usize) -> std::ops::Range<usize> {
        let a = self.row_start.get(i).copied().unwrap_or(0);
        let b = self.row_start.get(i + 1).copied().unwrap_or(a);
        a..b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp1() -> GraphSpec {
        let a = DMatrix::from_row_slice(3, 3, &[0., 0., 2., 0., 0., 3., 2., 3., 0.]);
        GraphSpec::from_adjacency(
            &a,
            vec![0., 3., 0.],
            vec![Vector2::zeros(); 3],
            Vector2::zeros(),
        )
        .unwrap()
    }

    #[test]
    fn csr_rows_follow_adjacency() {
        let g = exp1();
        let c = Csr::new(&g, 0.1, &[(2, 0, 0.3)]);
        assert_eq!(c.row_start, vec![0, 1, 2, 4]);
        assert_eq!(c.col, vec![2, 2, 0, 1]);
        assert_eq!(c.weight, vec![2., 3., 2., 3.]);
        assert_eq!(c.theta_m, vec![0.1, 0.1, 0.3, 0.1]);
    }

    #[test]
    fn l_plus_g_exp1() {
        // D = diag(2, 3, 5), G = diag(0, 3, 0): M = [[2,0,-2],[0,6,-3],[-2,-3,5]].
        let m = exp1().l_plus_g();
        assert_eq!(
            m,
            DMatrix::from_row_slice(3, 3, &[2., 0., -2., 0., 6., -3., -2., -3., 5.])
        );
    }

    #[test]
    fn rejects_bad_graphs() {
        let z = Vector2::zeros();
        let a = DMatrix::from_row_slice(2, 2, &[0., 1., 1., 0.]);
        assert_eq!(
            GraphSpec::from_adjacency(&a, vec![0., 0.], vec![z; 2], z),
            Err(ParamError::NoPinning)
        );
        let a = DMatrix::from_row_slice(2, 2, &[1., 1., 1., 0.]);
        assert_eq!(
            GraphSpec::from_adjacency(&a, vec![1., 0.], vec![z; 2], z),
            Err(ParamError::SelfLoop { index: 0 })
        );
        let a = DMatrix::from_row_slice(2, 2, &[0., -1., 1., 0.]);
        assert!(matches!(
            GraphSpec::from_adjacency(&a, vec![1., 0.], vec![z; 2], z),
            Err(ParamError::NegativeWeight { row: 0, col: 1, .. })
        ));
        let a = DMatrix::from_row_slice(2, 2, &[0., 1., 1., 0.]);
        assert!(matches!(
            GraphSpec::from_adjacency(&a, vec![1.], vec![z; 2], z),
            Err(ParamError::DimensionMismatch {
                field: "pinning",
                ..
            })
        ));
    }
}
