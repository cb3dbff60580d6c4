//! Power-iteration estimator of the rigidity eigenvector (eq. 17/24 corrected, docs/design/math.md)
//! and λ̂7 (Corollary V.4), fed by the consensus outputs.

use messages::{CHANNELS, POSITION, U_NULL_SPACE, U_SQ, V_DOT_U, Vec3};
use nalgebra::{Matrix3, Vector6};
use rigidity::null_space_block;
use scenario::{EigenGains, EstimatorMode};

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// Smallest `(min pivot / max pivot)²` of the Gram estimate's Cholesky factor that the
/// projected estimator inverts.
const GRAM_MIN_CONDITION: f64 = 1e-4;

/// `v̄2_i`: the mean of the three squared-component channels (eq. 24 corrected).
pub(crate) fn v2_bar(z: &[f64; CHANNELS]) -> f64 {
    (z[6] + z[7] + z[8]) / 3.0
}

/// `ū2_i = ‖û‖²/(3n)` as agent i estimates it.
pub(crate) fn u2_bar(z: &[f64; CHANNELS]) -> f64 {
    z[U_SQ] / 3.0
}

/// The two parts of an eigenvector estimator's rate: the power iteration's `−k2 (𝓡̂ x)_i`,
/// which the momentum filters, and the projection and normalisation terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EigenRate {
    pub power: Vec3,
    pub rest: Vec3,
    /// `(𝓡̂ x)_i`, the product the power term scales (the certificate's channels read it).
    pub product: Vec3,
    /// `(P x)_i`, the estimate's null-space part as the projection term sees it.
    pub projection: Vec3,
}

impl EigenRate {
    /// The Euler increment of one step of `dt`, through the heavy-ball `momentum` state
    /// (`β = gains.momentum`): `m ← β m + (1 − β)·dt·power`, `Δx = m + dt·rest`. Its fixed
    /// point is the plain iteration's (`m = dt·power`); a slow mode moves at the full
    /// `k2`, a stiff one sees `(1 − β)·k2` and rings at `√β` per step
    /// (docs/design/estimation.md). With β = 0 it is the plain Euler step, bit for bit.
    pub(crate) fn increment(&self, gains: &EigenGains, dt: f64, momentum: &mut Vec3) -> Vec3 {
        let beta = gains.momentum;
        if beta == 0.0 {
            return dt * (self.power + self.rest);
        }
        *momentum = beta * *momentum + ((1.0 - beta) * dt) * self.power;
        *momentum + dt * self.rest
    }
}

/// `v̂̇_i = −k1 (P v̂)_i − k2 (𝓡̂ v̂)_i − k3 (v̄2_i − 1) v̂_i`, with `P` the paper's `TTᵀ`
/// or the orthogonal projector onto the null space, both from consensus; `weights` are
/// the `W_ij` of `neighbours`, in order.
pub(crate) fn eigenvector_rate(
    cfg: &AgentConfig,
    n_live: usize,
    position: &Vec3,
    eigenvector: &Vec3,
    averages: &Averages,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> EigenRate {
    let (z, gram) = (averages.z, averages.gram.as_ref());
    let g = cfg.gains;
    let product = rigidity_product(eigenvector, neighbours, weights, |s| s.eigenvector);
    let projection = null_space_projection(cfg, n_live, position, z, gram, (0, v2_bar(z)));
    EigenRate {
        power: -g.k2 * product,
        rest: -g.k1 * projection - g.k3 * (v2_bar(z) - 1.0) * eigenvector,
        product,
        projection,
    }
}

/// The same iteration for λ8's eigenvector, deflated by v̂ (beyond the paper):
/// `û̇_i = −k1 (P û)_i − k1 v̂_i (v̂·û)/(v̂·v̂) − k2 (𝓡̂ û)_i − k3 (ū2_i − 1) û_i`, the two
/// inner products from consensus. At its equilibrium û ⊥ null space, û ⊥ v̂ and
/// `𝓡̂ û = (k3/k2)(1 − ū2) û`: with v̂ the eigenvector of λ7, û is that of λ8.
pub(crate) fn eigenvector8_rate(
    cfg: &AgentConfig,
    n_live: usize,
    position: &Vec3,
    own: (&Vec3, &Vec3),
    averages: &Averages,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> EigenRate {
    let (z, gram) = (averages.z, averages.gram.as_ref());
    let (eigenvector, eigenvector8) = own;
    let g = cfg.gains;
    let v_sq = 3.0 * v2_bar(z);
    let deflation = if v_sq > V_SQ_FLOOR {
        z[V_DOT_U] / v_sq * eigenvector
    } else {
        Vec3::zeros()
    };
    let product = rigidity_product(eigenvector8, neighbours, weights, |s| s.eigenvector8);
    let projection =
        null_space_projection(cfg, n_live, position, z, gram, (U_NULL_SPACE, u2_bar(z)));
    EigenRate {
        power: -g.k2 * product,
        product,
        rest: -g.k1 * (projection + deflation) - g.k3 * (u2_bar(z) - 1.0) * eigenvector8,
        projection,
    }
}

/// Below this mean `‖v̂_i‖²` v̂ carries no direction to deflate by.
pub(crate) const V_SQ_FLOOR: f64 = 1e-9;

/// `(P x)_i` for the vector x whose `T_iᵀ x_i` averages start at channel `first` and whose
/// mean squared component is `mean_sq` (`‖x‖² / 3n`), in a team of `n_live` robots (the
/// paper's `TTᵀ` sums over them; the projector's averages do not depend on the count).
///
/// `(P x)_i` is one block of `P x`, and a projector does not lengthen: `‖(P x)_i‖ ≤ ‖x‖ =
/// √(3 n mean_sq)`. Where the consensus's averages give more (in the first steps, before
/// they have averaged anything, with a Gram estimate near singular), the block is scaled
/// down to that length (docs/design/estimation.md).
fn null_space_projection(
    cfg: &AgentConfig,
    n_live: usize,
    position: &Vec3,
    z: &[f64; CHANNELS],
    gram: Option<&Gram>,
    (first, mean_sq): (usize, f64),
) -> Vec3 {
    let averages = Vector6::from_column_slice(&z[first..first + 6]);
    let block = null_space_block(position);
    match cfg.mode {
        EstimatorMode::Paper => n_live as f64 * (block * averages),
        EstimatorMode::Projected | EstimatorMode::Oracle => gram.map_or(Vec3::zeros(), |gram| {
            let projection = block * gram.solve(&averages);
            let length_sq = projection.norm_squared();
            let most_sq = 3.0 * n_live as f64 * mean_sq.max(0.0);
            if length_sq > most_sq {
                projection * (most_sq / length_sq).sqrt()
            } else {
                projection
            }
        }),
    }
}

/// What both eigenvector estimators of a step read from the consensus: the channels and
/// the factor of their Gram estimate ([`gram_factor`]), factored once per step.
pub(crate) struct Averages<'a> {
    pub z: &'a [f64; CHANNELS],
    pub gram: Option<Gram>,
}

/// The Cholesky factor of the consensus estimate of `TᵀT/n`, shared by both eigenvector
/// estimators of a step. `G = [[I, A], [Aᵀ, S]]` has an identity block, so its factor is
/// `L = [[I, 0], [Aᵀ, L₂]]` with `L₂L₂ᵀ = S − AᵀA` (the Schur complement): a 3 × 3 factor
/// instead of a 6 × 6 one (nalgebra's generic factor and solves took an eighth of a
/// simulated tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gram {
    a: Matrix3<f64>,
    /// `L₂`, row-major; only `j ≤ i` is used.
    l: [[f64; 3]; 3],
    /// `1 / (L₂)_ii`: the substitutions multiply (a division is several times slower).
    inverse_pivots: [f64; 3],
}

impl Gram {
    /// The factor of `[[I, a], [aᵀ, s]]` (`s` symmetric); `None` unless it is positive
    /// definite (every pivot's square positive), as nalgebra's `cholesky`.
    pub(crate) fn factor(a: &Matrix3<f64>, s: &Matrix3<f64>) -> Option<Self> {
        let schur = s - a.transpose() * a;
        let mut l = [[0.0; 3]; 3];
        let mut inverse_pivots = [0.0; 3];
        for i in 0..3 {
            for j in 0..=i {
                let dot: f64 = l[i][..j].iter().zip(&l[j][..j]).map(|(p, q)| p * q).sum();
                let sum = schur[(i, j)] - dot;
                if i == j {
                    if sum <= 0.0 || !sum.is_finite() {
                        return None;
                    }
                    l[i][i] = sum.sqrt();
                    inverse_pivots[i] = 1.0 / l[i][i];
                } else {
                    l[i][j] = sum * inverse_pivots[j];
                }
            }
        }
        Some(Self {
            a: *a,
            l,
            inverse_pivots,
        })
    }

    /// The diagonal of the whole factor `L`: three ones, then `L₂`'s.
    pub(crate) fn pivots(&self) -> [f64; 6] {
        std::array::from_fn(|i| if i < 3 { 1.0 } else { self.l[i - 3][i - 3] })
    }

    /// `G⁻¹ b`: `L₂L₂ᵀ x₂ = b₂ − Aᵀb₁` by forward and back substitution, then
    /// `x₁ = b₁ − A x₂`.
    pub(crate) fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let b1 = b.fixed_rows::<3>(0).into_owned();
        let rhs = b.fixed_rows::<3>(3) - self.a.transpose() * b1;
        let l = &self.l;
        let mut y = [0.0; 3];
        for i in 0..3 {
            let mut sum = rhs[i];
            for k in 0..i {
                sum -= l[i][k] * y[k];
            }
            y[i] = sum * self.inverse_pivots[i];
        }
        let mut x2 = [0.0; 3];
        for i in (0..3).rev() {
            let mut sum = y[i];
            for k in i + 1..3 {
                sum -= l[k][i] * x2[k];
            }
            x2[i] = sum * self.inverse_pivots[i];
        }
        let x2 = Vec3::from(x2);
        let x1 = b1 - self.a * x2;
        Vector6::new(x1.x, x1.y, x1.z, x2.x, x2.y, x2.z)
    }
}

/// `(𝓡̂ x)_i = Σ_j W_ij d_ij d_ijᵀ (x_i − x_j)` for the eigenvector block `pick` selects.
fn rigidity_product(
    own: &Vec3,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
    pick: impl Fn(&messages::AgentState) -> Vec3,
) -> Vec3 {
    neighbours
        .iter()
        .zip(weights)
        .map(|(nb, &(w, _))| w * nb.offset * nb.offset.dot(&(own - pick(nb.state))))
        .sum()
}

/// The factor of `TᵀT/n` that the projected estimator inverts, the Gram matrix built from
/// the consensus averages of `p̂` and its second moments: `[[I, A(p̄)], [A(p̄)ᵀ, avg(AᵀA)]]`.
/// `None` while it is too ill-conditioned to invert: the projection is then left out.
pub(crate) fn gram_factor(mode: EstimatorMode, z: &[f64; CHANNELS]) -> Option<Gram> {
    if mode == EstimatorMode::Paper {
        return None;
    }
    let p = POSITION;
    let (px, py, pz) = (z[p], z[p + 1], z[p + 2]);
    let (xx, yy, zz, xy, xz, yz) = (z[p + 3], z[p + 4], z[p + 5], z[p + 6], z[p + 7], z[p + 8]);
    #[rustfmt::skip]
    let rotation = Matrix3::new(
        py,  pz,  0.0,
        -px, 0.0, pz,
        0.0, -px, -py,
    );
    #[rustfmt::skip]
    let second = Matrix3::new(
        xx + yy, yz,      -xz,
        yz,      xx + zz, xy,
        -xz,     xy,      yy + zz,
    );
    // Until consensus has converged, the channels hold local (rank-3) moments and the
    // "Gram matrix" is singular or indefinite. Then the deflation term is left out: the
    // unscaled TTᵀ direction instead would have gain k1·μmax/n, far too stiff for the
    // step. The true Gram's conditioning is far above the threshold (μmin/μmax ≈ 0.02
    // for the octahedron), and consensus reaches it within a few time constants 1/γ.
    Gram::factor(&rotation, &second).filter(|c| {
        let pivots = c.pivots();
        let lo = pivots.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = pivots.iter().copied().fold(0.0, f64::max);
        lo * lo > GRAM_MIN_CONDITION * hi * hi
    })
}

#[cfg(test)]
mod tests {
    //! The hand-written factor against nalgebra's Cholesky on random matrices.

    use nalgebra::{Matrix3, Matrix6, Vector6};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    use super::{EigenRate, Gram};
    use messages::Vec3;
    use scenario::EigenGains;

    fn gains(k2: f64, momentum: f64) -> EigenGains {
        EigenGains {
            k1: 100.0,
            k2,
            k3: 200.0,
            momentum,
        }
    }

    #[test]
    fn without_momentum_the_increment_is_the_euler_step() {
        let rate = EigenRate {
            power: Vec3::new(0.3, -1.7, 2.9),
            rest: Vec3::new(-4.1, 0.2, 1.3),
            product: Vec3::zeros(),
            projection: Vec3::zeros(),
        };
        let mut m = Vec3::new(9.0, 9.0, 9.0);
        let step = rate.increment(&gains(5.0, 0.0), 1e-3, &mut m);
        assert_eq!(step, 1e-3 * (rate.power + rate.rest));
        assert_eq!(m, Vec3::new(9.0, 9.0, 9.0), "no momentum state is kept");
    }

    /// One mode of 𝓡 at eigenvalue `lambda`, shifted by the normalisation's equilibrium
    /// `+k2·λ7`: the heavy-ball step leaves the λ7 mode fixed and scales the λ8 one by the
    /// slow root of `z² − (1 + hλ7 + β − (1 − β)hλ8) z + β(1 + hλ7) = 0` per step, and a
    /// stiff mode at `(1 − β)·h·λmax = 0.75` decays (its roots have modulus `√β(1 + hλ7)`).
    #[test]
    fn heavy_ball_modes_follow_their_closed_form_roots() {
        let (dt, k2, beta) = (1e-3, 40.0, 0.7);
        let g = gains(k2, beta);
        let h = k2 * dt;
        let (lambda7, lambda8) = (2.0, 2.5);
        let lambda_max = 0.75 / ((1.0 - beta) * h);
        let run = |lambda: f64, steps: usize| {
            let (mut x, mut m) = (Vec3::new(1.0, 0.0, 0.0), Vec3::zeros());
            for _ in 0..steps {
                let rate = EigenRate {
                    power: -k2 * lambda * x,
                    rest: k2 * lambda7 * x,
                    product: lambda * x,
                    projection: Vec3::zeros(),
                };
                x += rate.increment(&g, dt, &mut m);
            }
            x.x
        };
        let steps = 3000;
        // The λ7 mode (roots 1 and c = β(1 + hλ7)), started without momentum, settles at
        // 1 + hλ7·β / (1 − c) of its start.
        let fixed = run(lambda7, steps);
        let transient = beta * (1.0 + h * lambda7);
        let settled = 1.0 + h * lambda7 * beta / (1.0 - transient);
        assert!(
            (fixed - settled).abs() < 1e-9,
            "lambda7 mode {fixed} against {settled}"
        );
        let b = 1.0 + h * lambda7 + beta - (1.0 - beta) * h * lambda8;
        let c = beta * (1.0 + h * lambda7);
        let slow = 0.5 * (b + (b * b - 4.0 * c).sqrt());
        let ratio = run(lambda8, steps + 1) / run(lambda8, steps);
        assert!(
            (ratio - slow).abs() < 1e-9,
            "lambda8 mode ratio {ratio} against {slow}"
        );
        assert!(
            (1.0 - slow) / dt > 0.99 * k2 * (lambda8 - lambda7),
            "the slow root keeps the full k2: {} 1/s",
            (1.0 - slow) / dt
        );
        // Complex roots of modulus √c: after 3000 steps below 1e-100.
        assert!(c.sqrt().powi(steps as i32) < 1e-150);
        let stiff = run(lambda_max, steps).abs();
        assert!(stiff < 1e-100, "stiff mode {stiff}");
    }

    #[test]
    fn gram_factor_and_solve_equal_nalgebras_cholesky() {
        let mut rng = StdRng::seed_from_u64(3);
        let mut definite = 0;
        for case in 0..2_000 {
            // G = [[I, A], [Aᵀ, S]], positive definite with a spread of conditionings
            // (S = AᵀA + a positive definite part) or indefinite (S symmetric, random).
            let a = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let r = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let s = if case % 4 == 3 {
                r + r.transpose()
            } else {
                a.transpose() * a
                    + r * r.transpose()
                    + Matrix3::identity() * 10f64.powi(-(case % 6))
            };
            let mut m = Matrix6::identity();
            m.fixed_view_mut::<3, 3>(0, 3).copy_from(&a);
            m.fixed_view_mut::<3, 3>(3, 0).copy_from(&a.transpose());
            m.fixed_view_mut::<3, 3>(3, 3).copy_from(&s);
            let b = Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0));
            match (Gram::factor(&a, &s), m.cholesky()) {
                (Some(ours), Some(theirs)) => {
                    definite += 1;
                    // Rounding grows with the conditioning, (max pivot / min pivot)².
                    let diagonal = theirs.l().diagonal();
                    let condition = (diagonal.max() / diagonal.min()).powi(2);
                    for (p, q) in ours.pivots().iter().zip(diagonal.iter()) {
                        assert!(
                            (p - q).abs() <= 1e-14 * condition * diagonal.max(),
                            "pivot {p} against {q}"
                        );
                    }
                    let (x, expected) = (ours.solve(&b), theirs.solve(&b));
                    let scale = expected.norm().max(1.0);
                    assert!(
                        (x - expected).norm() <= 1e-14 * condition * scale,
                        "{x} against {expected}"
                    );
                    let residual = (m * x - b).norm();
                    assert!(residual <= 1e-12 * m.norm() * scale, "residual {residual}");
                }
                (None, None) => {}
                (ours, theirs) => panic!("case {case}: {ours:?} against {theirs:?}"),
            }
        }
        assert!(definite > 1_200, "{definite} positive definite cases");
    }
}
