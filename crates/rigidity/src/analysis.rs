//! One framework's rigidity figures, as `swarm rigidity` prints them and the Python
//! package returns them: the same input, the same checks, the same field names.

use serde::{Deserialize, Serialize};

use crate::weights::{NoObstacles, WeightParams, pair_weights};
use crate::{Framework, RigidityError, Vec3, complete_graph, lambda7_gradient_fixed};

/// Largest team analysed: the dense 3n × 3n eigen-decomposition takes about a second at
/// this size and grows as n³ (n = 2000: minutes).
pub const MAX_AGENTS: usize = 400;
/// Largest coordinate magnitude, metres: far beyond any team, and far from the squares
/// of the rigidity matrix overflowing.
pub const MAX_COORDINATE: f64 = 1e6;

/// A framework to analyse. Without `weights`, the weights are those of `params` (eq. 11
/// without obstacles: sensing range, collision and formation factors) when it is given,
/// else 1 on every edge.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameworkInput {
    pub positions: Vec<[f64; 3]>,
    #[serde(default)]
    pub edges: Option<Vec<[usize; 2]>>,
    #[serde(default)]
    pub weights: Option<Vec<f64>>,
    /// A scenario's `[weights]` table.
    #[serde(default)]
    pub params: Option<WeightParams>,
}

/// The figures of one framework.
#[derive(Debug, Clone, Serialize)]
pub struct FrameworkReport {
    pub n: usize,
    pub lambda7: f64,
    pub lambda8: Option<f64>,
    pub rank: usize,
    pub infinitesimally_rigid: bool,
    /// All 3n eigenvalues, ascending.
    pub eigenvalues: Vec<f64>,
    /// The unit eigenvector of λ7, n × 3 (its sign is arbitrary).
    pub eigenvector: Vec<[f64; 3]>,
    /// `∂λ7/∂p_i` with the weights held fixed; `None` when λ7 is not simple.
    pub gradient: Option<Vec<[f64; 3]>>,
    /// The edges analysed, and one weight per edge.
    pub edges: Vec<[usize; 2]>,
    pub weights: Vec<f64>,
}

/// Why a framework was refused.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error("{n} positions: at most {MAX_AGENTS} agents (the decomposition grows as n^3)")]
    TooMany { n: usize },
    #[error(
        "positions[{index}] = {position:?}: coordinates must be finite and within ±{MAX_COORDINATE} m"
    )]
    TooFar { index: usize, position: [f64; 3] },
    #[error("give weights or params, not both")]
    WeightsAndParams,
    #[error("params: {0}")]
    Params(RigidityError),
    #[error(transparent)]
    Framework(#[from] RigidityError),
    #[error("the weighted rigidity matrix overflows (weights too large)")]
    Overflow,
}

/// Checks and decomposes one framework.
pub fn analyse(input: &FrameworkInput) -> Result<FrameworkReport, AnalysisError> {
    let n = input.positions.len();
    if n > MAX_AGENTS {
        return Err(AnalysisError::TooMany { n });
    }
    // NaN fails `<=`, so it is refused here too, by position.
    if let Some((index, p)) = input
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|x| x.abs() <= MAX_COORDINATE))
    {
        return Err(AnalysisError::TooFar {
            index,
            position: *p,
        });
    }
    let positions: Vec<Vec3> = input.positions.iter().map(|&p| Vec3::from(p)).collect();
    let pairs = input.edges.clone().unwrap_or_else(|| complete_graph(n));
    let derived;
    let weights = match (&input.weights, &input.params) {
        (Some(_), Some(_)) => return Err(AnalysisError::WeightsAndParams),
        (Some(w), None) => Some(w.as_slice()),
        (None, Some(params)) => {
            params.validate().map_err(AnalysisError::Params)?;
            derived = params_weights(params, &positions, &pairs);
            Some(derived.as_slice())
        }
        (None, None) => None,
    };
    let framework = Framework::from_parts(positions, &pairs, weights)?;
    let spectrum = framework.spectrum();
    if spectrum.eigenvalues().iter().any(|x| !x.is_finite()) {
        return Err(AnalysisError::Overflow);
    }
    let blocks = spectrum.rigidity_eigenvector_blocks();
    let gradient = spectrum.lambda7_is_simple().then(|| {
        lambda7_gradient_fixed(&framework, &blocks)
            .iter()
            .map(|g| [g.x, g.y, g.z])
            .collect()
    });
    Ok(FrameworkReport {
        n: framework.n(),
        lambda7: spectrum.lambda7(),
        lambda8: spectrum.lambda8(),
        rank: spectrum.rank(),
        infinitesimally_rigid: spectrum.is_infinitesimally_rigid(),
        eigenvalues: spectrum.eigenvalues().to_vec(),
        eigenvector: blocks.iter().map(|b| [b.x, b.y, b.z]).collect(),
        gradient,
        edges: framework.edges().iter().map(|e| [e.i, e.j]).collect(),
        weights: framework.edges().iter().map(|e| e.weight).collect(),
    })
}

/// The weight of eq. (11) of each listed pair, without obstacles. A pair whose indices
/// are out of range gets 0 here and is refused by the framework check that follows.
fn params_weights(params: &WeightParams, positions: &[Vec3], pairs: &[[usize; 2]]) -> Vec<f64> {
    let n = positions.len();
    let all = pair_weights(params, positions, &NoObstacles);
    let index = |u: usize, v: usize| u * n - u * (u + 1) / 2 + (v - u - 1);
    pairs
        .iter()
        .map(|&[i, j]| {
            let (u, v) = (i.min(j), i.max(j));
            if v < n && u != v {
                all[index(u, v)].weight
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn octahedron() -> Vec<[f64; 3]> {
        vec![
            [2.0, 0.0, 0.1],
            [-2.0, 0.2, 0.0],
            [0.0, 2.0, 0.0],
            [0.1, -2.0, 0.0],
            [0.0, 0.0, 2.0],
            [0.0, 0.1, -2.0],
        ]
    }

    #[test]
    fn the_eigenvector_is_a_unit_vector_whose_rayleigh_quotient_is_lambda7() {
        let report = analyse(&FrameworkInput {
            positions: octahedron(),
            ..Default::default()
        })
        .unwrap();
        let v: Vec<Vec3> = report.eigenvector.iter().map(|&b| Vec3::from(b)).collect();
        let norm: f64 = v.iter().map(|b| b.norm_squared()).sum();
        assert!((norm - 1.0).abs() < 1e-12, "{norm}");
        // λ7 = Σ W_ij ((p_i − p_j)·(v_i − v_j))² for a unit eigenvector.
        let p: Vec<Vec3> = octahedron().into_iter().map(Vec3::from).collect();
        let quotient: f64 = report
            .edges
            .iter()
            .zip(&report.weights)
            .map(|(&[i, j], w)| w * ((p[i] - p[j]).dot(&(v[i] - v[j]))).powi(2))
            .sum();
        assert!((quotient - report.lambda7).abs() < 1e-10 * report.lambda7);
    }

    #[test]
    fn params_give_the_pair_weights_of_eq_11_on_the_edges_asked() {
        let params = WeightParams::default();
        let positions = octahedron();
        let p: Vec<Vec3> = positions.iter().map(|&b| Vec3::from(b)).collect();
        let all = pair_weights(&params, &p, &NoObstacles);
        let report = analyse(&FrameworkInput {
            positions,
            edges: Some(vec![[4, 1], [0, 2], [3, 5]]),
            params: Some(params),
            ..Default::default()
        })
        .unwrap();
        let expect = |u: usize, v: usize| {
            all.iter()
                .find(|w| w.u == u && w.v == v)
                .map(|w| w.weight)
                .unwrap()
        };
        assert_eq!(
            report.weights,
            vec![expect(1, 4), expect(0, 2), expect(3, 5)]
        );
        assert!(report.weights.iter().all(|&w| w > 0.0 && w < 1.0));
    }

    #[test]
    fn bad_frameworks_are_refused_with_the_reason() {
        let mut nan = octahedron();
        nan[2][1] = f64::NAN;
        let refusal = |input: FrameworkInput| analyse(&input).unwrap_err().to_string();
        assert!(
            refusal(FrameworkInput {
                positions: nan,
                ..Default::default()
            })
            .starts_with("positions[2] = [0.0, NaN, 0.0]"),
        );
        assert_eq!(
            refusal(FrameworkInput {
                positions: octahedron(),
                weights: Some(vec![1.0; 15]),
                params: Some(WeightParams::default()),
                ..Default::default()
            }),
            "give weights or params, not both"
        );
        assert!(
            refusal(FrameworkInput {
                positions: octahedron(),
                params: Some(WeightParams {
                    formation_sigma: -1.0,
                    ..Default::default()
                }),
                ..Default::default()
            })
            .starts_with("params: "),
        );
    }
}
