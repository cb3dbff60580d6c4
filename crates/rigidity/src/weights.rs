//! The state-dependent weights of eq. (11), `W_uv = α_uv β_uv γa_uv γb_uv`, with the
//! default shapes of docs/design/math.md and analytic gradients.

use serde::{Deserialize, Serialize};

use crate::potential::positive;
use crate::{Edge, Framework, RigidityError, Vec3, smoothstep};

/// Shape parameters of the weights, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeightParams {
    /// Sensing range `D`: γa and the link vanish at and beyond it.
    pub sensing_range: f64,
    /// `D_fade`: γa starts to fall below 1 here.
    pub sensing_fade_start: f64,
    /// `ℓ_min`: minimum distance to another robot, and minimum line-of-sight clearance.
    pub min_clearance: f64,
    /// `ℓ_safe`: above this distance the collision and occlusion factors are 1.
    pub safe_clearance: f64,
    /// `ℓ_min` of the line-of-sight factor γb alone, when it differs from the collision
    /// distance: how close a segment may pass an obstacle surface before the range sensor
    /// loses the link. The paper uses one `ℓ_min` for both; `None` keeps it so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub los_min_clearance: Option<f64>,
    /// `ℓ_safe` of γb alone (`None`: `safe_clearance`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub los_safe_clearance: Option<f64>,
    /// `ℓ0`: desired inter-agent distance (peak of β).
    pub formation_distance: f64,
    /// `σβ`: width of β.
    pub formation_sigma: f64,
}

impl Default for WeightParams {
    fn default() -> Self {
        Self {
            sensing_range: 6.0,
            sensing_fade_start: 4.8,
            min_clearance: 1.0,
            safe_clearance: 1.6,
            los_min_clearance: None,
            los_safe_clearance: None,
            formation_distance: 4.0,
            formation_sigma: 2.0,
        }
    }
}

impl WeightParams {
    pub fn validate(&self) -> Result<(), RigidityError> {
        positive("sensing_range", self.sensing_range)?;
        positive("sensing_fade_start", self.sensing_fade_start)?;
        positive("min_clearance", self.min_clearance)?;
        positive("safe_clearance", self.safe_clearance)?;
        positive("formation_distance", self.formation_distance)?;
        positive("formation_sigma", self.formation_sigma)?;
        if self.sensing_fade_start >= self.sensing_range {
            return Err(RigidityError::InvalidParameter {
                key: "sensing_fade_start",
                value: self.sensing_fade_start,
                reason: "must be < sensing_range (D_fade < D)",
            });
        }
        if self.min_clearance >= self.safe_clearance {
            return Err(RigidityError::InvalidParameter {
                key: "min_clearance",
                value: self.min_clearance,
                reason: "must be < safe_clearance (l_min < l_safe)",
            });
        }
        if let Some(value) = self.los_min_clearance {
            positive("los_min_clearance", value)?;
        }
        if let Some(value) = self.los_safe_clearance {
            positive("los_safe_clearance", value)?;
        }
        if self.los_min() >= self.los_safe() {
            return Err(RigidityError::InvalidParameter {
                key: "los_min_clearance",
                value: self.los_min(),
                reason: "must be < los_safe_clearance (each defaults to min_clearance / safe_clearance)",
            });
        }
        if self.los_safe() >= self.sensing_range {
            return Err(RigidityError::InvalidParameter {
                key: "los_safe_clearance",
                value: self.los_safe(),
                reason: "must be < sensing_range",
            });
        }
        if self.safe_clearance >= self.sensing_range {
            return Err(RigidityError::InvalidParameter {
                key: "safe_clearance",
                value: self.safe_clearance,
                reason: "must be < sensing_range (l_safe < D)",
            });
        }
        Ok(())
    }

    /// γa(ℓ) = s((D − ℓ)/(D − D_fade)) and dγa/dℓ.
    pub fn gamma_range(&self, distance: f64) -> (f64, f64) {
        let width = self.sensing_range - self.sensing_fade_start;
        let (value, ds) = smoothstep((self.sensing_range - distance) / width);
        (value, -ds / width)
    }

    /// s((ℓ − ℓ_min)/(ℓ_safe − ℓ_min)) and its derivative: each factor of the collision
    /// term c_u.
    pub fn clearance_factor(&self, clearance: f64) -> (f64, f64) {
        step_factor(clearance, self.min_clearance, self.safe_clearance)
    }

    /// γb of a line-of-sight clearance and its derivative: the clearance factor with the
    /// line-of-sight distances.
    pub fn los_factor(&self, clearance: f64) -> (f64, f64) {
        step_factor(clearance, self.los_min(), self.los_safe())
    }

    /// The line of sight's `ℓ_min`: `los_min_clearance`, else `min_clearance`.
    pub fn los_min(&self) -> f64 {
        self.los_min_clearance.unwrap_or(self.min_clearance)
    }

    /// The line of sight's `ℓ_safe`: `los_safe_clearance`, else `safe_clearance`.
    pub fn los_safe(&self) -> f64 {
        self.los_safe_clearance.unwrap_or(self.safe_clearance)
    }

    /// How far from an obstacle any clearance factor still sees it.
    pub fn obstacle_reach(&self) -> f64 {
        self.safe_clearance.max(self.los_safe())
    }

    /// β(ℓ) = exp(−(ℓ − ℓ0)² / (2σβ²)) and dβ/dℓ.
    pub fn beta(&self, distance: f64) -> (f64, f64) {
        let offset = distance - self.formation_distance;
        let sigma2 = self.formation_sigma * self.formation_sigma;
        let value = (-offset * offset / (2.0 * sigma2)).exp();
        (value, -offset / sigma2 * value)
    }

    /// Whether a link `u–v` is sensed (Definition III.1): `ℓ_uv < D` and, where there are
    /// obstacles, line-of-sight clearance `ℓ_uvo > ℓ_min`. Every weight is exactly zero
    /// outside this set.
    pub fn link_sensed(&self, distance: f64, los_clearance: Option<f64>) -> bool {
        distance < self.sensing_range && los_clearance.is_none_or(|c| c > self.los_min())
    }
}

fn step_factor(clearance: f64, min: f64, safe: f64) -> (f64, f64) {
    let width = safe - min;
    let (value, ds) = smoothstep((clearance - min) / width);
    (value, ds / width)
}

/// Distance from a point to the nearest obstacle and its gradient w.r.t. the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointClearance {
    pub distance: f64,
    pub gradient: Vec3,
}

/// Distance from a segment `[a, b]` to the nearest obstacle and its gradients w.r.t. the
/// two end points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentClearance {
    pub distance: f64,
    pub gradient_a: Vec3,
    pub gradient_b: Vec3,
}

/// What the weights need to know of the obstacles. `None`: there is no obstacle at all,
/// so the clearance factors are 1.
pub trait Obstacles {
    fn point_clearance(&self, point: &Vec3) -> Option<PointClearance>;
    fn segment_clearance(&self, a: &Vec3, b: &Vec3) -> Option<SegmentClearance>;
    /// The name of the obstacle nearest to `point` (as a config path, e.g.
    /// `world.cylinders[2]`), for messages; `None` when there is none within reach or the
    /// implementation keeps no names.
    fn nearest_name(&self, _point: &Vec3) -> Option<String> {
        None
    }
}

/// Empty space.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObstacles;

impl Obstacles for NoObstacles {
    fn point_clearance(&self, _: &Vec3) -> Option<PointClearance> {
        None
    }
    fn segment_clearance(&self, _: &Vec3, _: &Vec3) -> Option<SegmentClearance> {
        None
    }
}

/// The four factors of one pair's weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factors {
    pub alpha: f64,
    pub beta: f64,
    pub gamma_range: f64,
    pub gamma_los: f64,
}

/// One pair's weight `W_uv` (u < v), its factors, and `∂W_uv/∂p_k` for every agent k.
#[derive(Debug, Clone, PartialEq)]
pub struct PairWeight {
    pub u: usize,
    pub v: usize,
    pub weight: f64,
    pub factors: Factors,
    pub gradient: Vec<Vec3>,
}

/// Unit vector from `b` to `a` and the distance, with a zero direction for coincident
/// points (a collision, where every weight is zero anyway).
fn direction(a: &Vec3, b: &Vec3) -> (f64, Vec3) {
    let d = a - b;
    let distance = d.norm();
    if distance > 1e-12 {
        (distance, d / distance)
    } else {
        (distance, Vec3::zeros())
    }
}

/// The product rule for `c = Π_m f_m(d_m)`: given each factor's value `f_m`, derivative
/// `f_m'` and distance gradient `∇d_m`, returns `c` and each factor's contribution
/// `(Π_{q≠m} f_q) f_m' ∇d_m` to `∇c` (exact also where some `f_q` is zero).
pub fn product_rule(terms: &[(f64, f64, Vec3)]) -> (f64, Vec<Vec3>) {
    let (value, contributions) = product_rule_lazy(terms);
    (value, contributions.collect())
}

/// [`product_rule`] with the contributions computed as they are read (no allocation: an
/// agent sums them at every step).
pub fn product_rule_lazy(terms: &[(f64, f64, Vec3)]) -> (f64, impl Iterator<Item = Vec3> + '_) {
    product_rule_of(terms.iter().copied())
}

/// [`product_rule_lazy`] over terms read as often as needed from an iterator that can be
/// cloned (an agent's neighbours, mapped): not even the list of terms is built.
pub fn product_rule_of<I>(terms: I) -> (f64, impl Iterator<Item = Vec3>)
where
    I: Iterator<Item = (f64, f64, Vec3)> + Clone,
{
    let value = terms.clone().map(|t| t.0).product();
    let contributions = terms
        .clone()
        .enumerate()
        .map(move |(m, (_, derivative, direction))| {
            if derivative == 0.0 {
                return Vec3::zeros();
            }
            let others: f64 = terms
                .clone()
                .enumerate()
                .filter(|&(q, _)| q != m)
                .map(|(_, t)| t.0)
                .product();
            others * derivative * direction
        });
    (value, contributions)
}

/// The collision factor `c_u = Π_{k≠u} s(ℓ_uk) · s(o_u)` (s: the clearance factor) and
/// its gradient w.r.t. every agent. Every other robot counts as sensed for proximity; a
/// robot farther than ℓ_safe contributes a factor of exactly 1.
pub fn collision_factor(
    params: &WeightParams,
    positions: &[Vec3],
    obstacles: &dyn Obstacles,
    u: usize,
) -> (f64, Vec<Vec3>) {
    collision_factor_with(
        params,
        positions,
        obstacles.point_clearance(&positions[u]),
        u,
    )
}

/// [`collision_factor`] with robot u's obstacle clearance already known.
fn collision_factor_with(
    params: &WeightParams,
    positions: &[Vec3],
    obstacle: Option<PointClearance>,
    u: usize,
) -> (f64, Vec<Vec3>) {
    // Each factor: value, derivative w.r.t. its distance, and that distance's gradient
    // w.r.t. p_u and (for robots) the other robot k.
    let mut factors: Vec<(f64, f64, Vec3, Option<usize>)> = Vec::with_capacity(positions.len());
    for (k, pk) in positions.iter().enumerate() {
        if k != u {
            let (distance, unit) = direction(&positions[u], pk);
            let (value, derivative) = params.clearance_factor(distance);
            factors.push((value, derivative, unit, Some(k)));
        }
    }
    if let Some(c) = obstacle {
        let (value, derivative) = params.clearance_factor(c.distance);
        factors.push((value, derivative, c.gradient, None));
    }
    let terms: Vec<(f64, f64, Vec3)> = factors.iter().map(|f| (f.0, f.1, f.2)).collect();
    let (value, contributions) = product_rule(&terms);
    let mut gradient = vec![Vec3::zeros(); positions.len()];
    for (g, &(_, _, _, other)) in contributions.iter().zip(&factors) {
        gradient[u] += g;
        if let Some(k) = other {
            gradient[k] -= g;
        }
    }
    (value, gradient)
}

/// What the weights need from the obstacles at one placement: every robot's clearance
/// and, for every pair u < v within sensing range, its line of sight's clearance (a pair
/// out of range has zero weight whatever its line of sight).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Clearances {
    pub point: Vec<Option<PointClearance>>,
    /// Pair-indexed in the lexicographic order of the complete graph.
    pub segment: Vec<Option<SegmentClearance>>,
}

impl Clearances {
    pub fn query(params: &WeightParams, positions: &[Vec3], obstacles: &dyn Obstacles) -> Self {
        Self {
            point: positions
                .iter()
                .map(|p| obstacles.point_clearance(p))
                .collect(),
            segment: Self::segments(params, positions, obstacles),
        }
    }

    /// The [`Clearances::segment`] part alone (for a caller that has the points).
    pub fn segments(
        params: &WeightParams,
        positions: &[Vec3],
        obstacles: &dyn Obstacles,
    ) -> Vec<Option<SegmentClearance>> {
        let n = positions.len();
        let mut distances = Vec::with_capacity(n * n.saturating_sub(1) / 2);
        for u in 0..n {
            for v in u + 1..n {
                distances.push((positions[u] - positions[v]).norm());
            }
        }
        Self::segments_from(params, positions, &distances, obstacles)
    }

    /// [`Clearances::segments`] from the pairs' distances already known, in the same
    /// lexicographic pair order (any distance at or beyond the range stands for "out of
    /// range", e.g. infinity for a pair a broad phase left out).
    pub fn segments_from(
        params: &WeightParams,
        positions: &[Vec3],
        distances: &[f64],
        obstacles: &dyn Obstacles,
    ) -> Vec<Option<SegmentClearance>> {
        let n = positions.len();
        let mut segment = Vec::with_capacity(distances.len());
        for u in 0..n {
            for v in u + 1..n {
                segment.push(if distances[segment.len()] < params.sensing_range {
                    obstacles.segment_clearance(&positions[u], &positions[v])
                } else {
                    None
                });
            }
        }
        segment
    }
}

/// `W_uv` and its gradient for every pair u < v of the complete graph, computed from true
/// (or centrally known) positions: the reference the distributed controller approximates.
pub fn pair_weights(
    params: &WeightParams,
    positions: &[Vec3],
    obstacles: &dyn Obstacles,
) -> Vec<PairWeight> {
    pair_weights_with(params, positions, obstacles, true)
}

fn pair_weights_with(
    params: &WeightParams,
    positions: &[Vec3],
    obstacles: &dyn Obstacles,
    gradients: bool,
) -> Vec<PairWeight> {
    let clearances = Clearances::query(params, positions, obstacles);
    pair_weights_from(params, positions, &clearances, gradients)
}

/// The weights (and, when `gradients`, their gradients) from clearances already queried.
pub fn pair_weights_from(
    params: &WeightParams,
    positions: &[Vec3],
    clearances: &Clearances,
    gradients: bool,
) -> Vec<PairWeight> {
    let n = positions.len();
    let collision: Vec<(f64, Vec<Vec3>)> = (0..n)
        .map(|u| collision_factor_with(params, positions, clearances.point[u], u))
        .collect();
    let mut pairs = Vec::with_capacity(n * (n.saturating_sub(1)) / 2);
    for u in 0..n {
        for v in u + 1..n {
            let (distance, unit) = direction(&positions[u], &positions[v]);
            let (gamma_range, d_gamma_range) = params.gamma_range(distance);
            let (beta, d_beta) = params.beta(distance);
            let (gamma_los, los_grad_u, los_grad_v) = match clearances.segment[pairs.len()] {
                Some(c) => {
                    let (value, derivative) = params.los_factor(c.distance);
                    (value, derivative * c.gradient_a, derivative * c.gradient_b)
                }
                None => (1.0, Vec3::zeros(), Vec3::zeros()),
            };
            let (cu, grad_cu) = (collision[u].0, &collision[u].1);
            let (cv, grad_cv) = (collision[v].0, &collision[v].1);
            let alpha = cu * cv;
            let weight = alpha * beta * gamma_range * gamma_los;

            // Product rule. Distance factors move with p_u along `unit`, with p_v against.
            let distance_part =
                alpha * gamma_los * (d_beta * gamma_range + beta * d_gamma_range) * unit;
            let los_part = alpha * beta * gamma_range;
            let alpha_part = beta * gamma_range * gamma_los;
            let mut gradient: Vec<Vec3> = Vec::new();
            if gradients {
                gradient = (0..n)
                    .map(|k| alpha_part * (cv * grad_cu[k] + cu * grad_cv[k]))
                    .collect();
                gradient[u] += distance_part + los_part * los_grad_u;
                gradient[v] += -distance_part + los_part * los_grad_v;
            }

            pairs.push(PairWeight {
                u,
                v,
                weight,
                factors: Factors {
                    alpha,
                    beta,
                    gamma_range,
                    gamma_los,
                },
                gradient,
            });
        }
    }
    pairs
}

/// The weighted framework `(K_n, p, W(p))` of the given pair weights.
pub fn weighted_framework(
    positions: Vec<Vec3>,
    pairs: &[PairWeight],
) -> Result<Framework, RigidityError> {
    let edges = pairs
        .iter()
        .map(|p| Edge {
            i: p.u,
            j: p.v,
            weight: p.weight,
        })
        .collect();
    Framework::new(positions, edges)
}
