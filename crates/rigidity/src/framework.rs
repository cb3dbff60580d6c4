use nalgebra::{DMatrix, Matrix3};
use std::collections::HashMap;

use crate::{RigidityError, Spectrum, Vec3};

/// An undirected edge `{i, j}` with its weight `W_ij ≥ 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    pub i: usize,
    pub j: usize,
    pub weight: f64,
}

/// A validated weighted framework `(G, p, W)` in 3-D.
#[derive(Debug, Clone, PartialEq)]
pub struct Framework {
    positions: Vec<Vec3>,
    edges: Vec<Edge>,
}

impl Framework {
    /// Validates positions and edges: `n ≥ 3`, finite coordinates, indices in range, no
    /// self-loops or duplicate edges (in either orientation), finite weights `≥ 0`.
    pub fn new(positions: Vec<Vec3>, edges: Vec<Edge>) -> Result<Self, RigidityError> {
        let n = positions.len();
        if n < 3 {
            return Err(RigidityError::TooFewAgents { n });
        }
        for (agent, p) in positions.iter().enumerate() {
            for (axis, value) in ['x', 'y', 'z'].into_iter().zip(p.iter().copied()) {
                if !value.is_finite() {
                    return Err(RigidityError::NonFinitePosition { agent, axis, value });
                }
            }
        }
        let mut seen: HashMap<(usize, usize), usize> = HashMap::with_capacity(edges.len());
        for (index, e) in edges.iter().enumerate() {
            for agent in [e.i, e.j] {
                if agent >= n {
                    return Err(RigidityError::EdgeOutOfRange {
                        edge: index,
                        i: e.i,
                        j: e.j,
                        index: agent,
                        n,
                    });
                }
            }
            if e.i == e.j {
                return Err(RigidityError::SelfLoop {
                    edge: index,
                    agent: e.i,
                });
            }
            if !e.weight.is_finite() || e.weight < 0.0 {
                return Err(RigidityError::InvalidWeight {
                    edge: index,
                    weight: e.weight,
                });
            }
            let key = (e.i.min(e.j), e.i.max(e.j));
            if let Some(&first) = seen.get(&key) {
                return Err(RigidityError::DuplicateEdge {
                    edge: index,
                    i: e.i,
                    j: e.j,
                    first,
                });
            }
            seen.insert(key, index);
        }
        Ok(Self { positions, edges })
    }

    /// Builds edges from index pairs and an optional weight list (default: every weight 1).
    pub fn from_parts(
        positions: Vec<Vec3>,
        pairs: &[[usize; 2]],
        weights: Option<&[f64]>,
    ) -> Result<Self, RigidityError> {
        if let Some(w) = weights
            && w.len() != pairs.len()
        {
            return Err(RigidityError::WeightCount {
                expected: pairs.len(),
                got: w.len(),
            });
        }
        let edges = pairs
            .iter()
            .enumerate()
            .map(|(k, &[i, j])| Edge {
                i,
                j,
                weight: weights.map_or(1.0, |w| w[k]),
            })
            .collect();
        Self::new(positions, edges)
    }

    /// The complete graph `K_n` with one weight on every edge.
    pub fn complete(positions: Vec<Vec3>, weight: f64) -> Result<Self, RigidityError> {
        let pairs = complete_graph(positions.len());
        let weights = vec![weight; pairs.len()];
        Self::from_parts(positions, &pairs, Some(&weights))
    }

    pub fn n(&self) -> usize {
        self.positions.len()
    }

    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// The (unweighted) rigidity matrix `R(p)`, m × 3n: row k of edge `{i, j}` holds
    /// `(p_i − p_j)ᵀ` in agent i's columns and `(p_j − p_i)ᵀ` in agent j's.
    pub fn rigidity_matrix(&self) -> DMatrix<f64> {
        let mut r = DMatrix::zeros(self.edges.len(), 3 * self.n());
        for (row, e) in self.edges.iter().enumerate() {
            let d = self.positions[e.i] - self.positions[e.j];
            for axis in 0..3 {
                r[(row, 3 * e.i + axis)] = d[axis];
                r[(row, 3 * e.j + axis)] = -d[axis];
            }
        }
        r
    }

    /// The symmetric rigidity matrix `𝓡 = R(p)ᵀ W R(p)`, 3n × 3n, assembled block by
    /// block (`W_ij d_ij d_ijᵀ` on the diagonal blocks, its negative off the diagonal)
    /// instead of through the m × 3n product.
    pub fn symmetric_rigidity_matrix(&self) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(3 * self.n(), 3 * self.n());
        for e in &self.edges {
            let d = self.positions[e.i] - self.positions[e.j];
            let block: Matrix3<f64> = e.weight * d * d.transpose();
            let (a, b) = (3 * e.i, 3 * e.j);
            let mut add = |r: usize, c: usize, sign: f64| {
                let mut view = m.fixed_view_mut::<3, 3>(r, c);
                view += sign * block;
            };
            add(a, a, 1.0);
            add(b, b, 1.0);
            add(a, b, -1.0);
            add(b, a, -1.0);
        }
        m
    }

    /// The distributed block product `(𝓡 x)_i = Σ_{j∈N_i} W_ij d_ij d_ijᵀ (x_i − x_j)`:
    /// what agent i computes from its own and its neighbours' entries of `x`.
    pub fn apply(&self, x: &[Vec3]) -> Vec<Vec3> {
        assert_eq!(x.len(), self.n(), "one 3-vector per agent");
        let mut out = vec![Vec3::zeros(); self.n()];
        for e in &self.edges {
            let d = self.positions[e.i] - self.positions[e.j];
            let term = e.weight * d * d.dot(&(x[e.i] - x[e.j]));
            out[e.i] += term;
            out[e.j] -= term;
        }
        out
    }

    /// Eigen-decomposition of the symmetric rigidity matrix.
    pub fn spectrum(&self) -> Spectrum {
        Spectrum::of_symmetric(self.symmetric_rigidity_matrix())
    }

    /// The eigenvalues alone, ascending: what a recorder needs, at a fraction of
    /// [`Framework::spectrum`]'s cost for large teams (no eigenvectors are accumulated).
    pub fn eigenvalues(&self) -> Vec<f64> {
        let mut eigenvalues: Vec<f64> = self
            .symmetric_rigidity_matrix()
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .collect();
        eigenvalues.sort_by(f64::total_cmp);
        eigenvalues
    }
}

/// Every pair `i < j` of `0..n`, in lexicographic order.
pub fn complete_graph(n: usize) -> Vec<[usize; 2]> {
    (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| [i, j]))
        .collect()
}

/// The smallest distance between two of `positions` (∞ for fewer than two).
pub fn min_pair_distance(positions: &[Vec3]) -> f64 {
    let mut min = f64::INFINITY;
    for (k, p) in positions.iter().enumerate() {
        for q in &positions[k + 1..] {
            min = min.min((p - q).norm());
        }
    }
    min
}
