//! The interaction graph as loaded from config: adjacency A (row i = agent i, a_ij > 0 means i
//! listens to j), pinning gains G and the leader reference x_0, with the paper's Assumptions 1–2
//! checked at construction and the spectrum of L + G (L = D − A) for the report.

use nalgebra::{Complex, DMatrix, DVector, Vector3};

/// A validated graph: square, non-negative, zero diagonal, and every agent reaches a pinned agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    adjacency: DMatrix<f64>,
    pinning: DVector<f64>,
    leader_m: Vector3<f64>,
}

/// Why a graph is not acceptable; indices are agent indices (0-based).
#[derive(Debug, Clone, PartialEq)]
pub enum GraphViolation {
    /// Nobody is pinned.
    NoPinned,
    /// These agents have no path to a pinned agent.
    Unreachable(Vec<usize>),
}

impl Graph {
    /// Build from an N×N adjacency and N pinning gains that are already known to be finite,
    /// non-negative and zero on the diagonal; checks Assumptions 1–2.
    pub(crate) fn new(
        adjacency: DMatrix<f64>,
        pinning: DVector<f64>,
        leader_m: Vector3<f64>,
    ) -> Result<Graph, GraphViolation> {
        let g = Graph {
            adjacency,
            pinning,
            leader_m,
        };
        if g.pinning.iter().all(|&gi| gi <= 0.0) {
            return Err(GraphViolation::NoPinned);
        }
        let unreachable = g.unreachable();
        if !unreachable.is_empty() {
            return Err(GraphViolation::Unreachable(unreachable));
        }
        Ok(g)
    }

    /// Number of agents N.
    pub fn len(&self) -> usize {
        self.pinning.len()
    }

    /// Whether there are no agents (never true for a validated config).
    pub fn is_empty(&self) -> bool {
        self.pinning.is_empty()
    }

    /// The adjacency matrix A (a_ij: weight with which i uses j's information).
    pub fn adjacency(&self) -> &DMatrix<f64> {
        &self.adjacency
    }

    /// a_ij, 0 outside the matrix.
    pub fn weight(&self, i: usize, j: usize) -> f64 {
        self.adjacency.get((i, j)).copied().unwrap_or(0.0)
    }

    /// Pinning gains g_i.
    pub fn pinning(&self) -> &DVector<f64> {
        &self.pinning
    }

    /// g_i, 0 outside the vector.
    pub fn pin(&self, i: usize) -> f64 {
        self.pinning.get(i).copied().unwrap_or(0.0)
    }

    /// Leader reference x_0, m (z is the formation height).
    pub fn leader_m(&self) -> Vector3<f64> {
        self.leader_m
    }

    /// N_i = { j : a_ij > 0 }.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).filter(move |&j| self.weight(i, j) > 0.0)
    }

    /// L = D − A with d_i = Σ_j a_ij.
    pub fn laplacian(&self) -> DMatrix<f64> {
        let n = self.len();
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                self.adjacency.row(i).sum() - self.weight(i, i)
            } else {
                -self.weight(i, j)
            }
        })
    }

    /// L + G.
    pub fn l_plus_g(&self) -> DMatrix<f64> {
        self.laplacian() + DMatrix::from_diagonal(&self.pinning)
    }

    /// Whether A is symmetric (then L + G is symmetric with real eigenvalues).
    pub fn is_symmetric(&self) -> bool {
        (&self.adjacency - self.adjacency.transpose()).amax() <= 1e-12
    }

    /// Eigenvalues of L + G, sorted by real part then imaginary part. Symmetric graphs use the
    /// symmetric solver (exactly real); others the real Schur form. Empty if Schur fails to
    /// converge (not expected for small matrices).
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        let m = self.l_plus_g();
        let mut eig: Vec<Complex<f64>> = if self.is_symmetric() {
            m.symmetric_eigenvalues()
                .iter()
                .map(|&re| Complex::new(re, 0.0))
                .collect()
        } else {
            match nalgebra::linalg::Schur::try_new(m, 1e-12, 10_000) {
                Some(schur) => schur.complex_eigenvalues().iter().copied().collect(),
                None => Vec::new(),
            }
        };
        eig.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        eig
    }

    /// Agents with no directed path (following a_ij > 0 from i to j) to an agent with g > 0.
    fn unreachable(&self) -> Vec<usize> {
        let n = self.len();
        let mut reaches: Vec<bool> = (0..n).map(|i| self.pin(i) > 0.0).collect();
        loop {
            let mut changed = false;
            for i in 0..n {
                let already = reaches.get(i).copied().unwrap_or(true);
                if !already
                    && self
                        .neighbours(i)
                        .any(|j| reaches.get(j).copied().unwrap_or(false))
                {
                    if let Some(r) = reaches.get_mut(i) {
                        *r = true;
                    }
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        reaches
            .iter()
            .enumerate()
            .filter(|(_, &r)| !r)
            .map(|(i, _)| i)
            .collect()
    }
}
