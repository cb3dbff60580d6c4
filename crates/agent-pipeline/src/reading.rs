//! What an agent reads of λ7 and λ8 from its consensus averages: the two estimators' own
//! readings (Corollary V.4), the estimate it publishes, and the certificate that bounds
//! that estimate's error (docs/design/estimation.md).

use messages::{CHANNELS, MODEL_ERROR, RAYLEIGH, RESIDUAL_SQ, Vec3};
use nalgebra::Vector6;
use scenario::EigenGains;

use crate::eigen::{Averages, EigenRate, Gram, V_SQ_FLOOR, u2_bar, v2_bar};

/// `λ̂8_i = (k3/k2)(1 − ū2_i)`, as λ̂7 from v̄2.
pub(crate) fn lambda8_hat(gains: &EigenGains, z: &[f64; CHANNELS]) -> f64 {
    gains.k3 / gains.k2 * (1.0 - u2_bar(z))
}

/// v̂'s reading `(k3/k2)(1 − v̄2)`.
pub(crate) fn lambda7_hat(gains: &EigenGains, z: &[f64; CHANNELS]) -> f64 {
    gains.k3 / gains.k2 * (1.0 - v2_bar(z))
}

/// `[v̂'s, û's]` readings of their eigenvalues from the consensus averages `z`, in the
/// estimators' order (what the controller and the trust rule read; [`lower_first`] is
/// what an agent publishes).
pub(crate) fn readings(gains: &EigenGains, z: &[f64; CHANNELS]) -> [f64; 2] {
    [lambda7_hat(gains, z), lambda8_hat(gains, z)]
}

/// The estimates of λ7 and λ8 from the two estimators' readings `[v̂'s, û's]`: the lower
/// first. After a crossing (λ7 fell on a mode v̂ was not on, which û, deflated by v̂,
/// finds) v̂ stays on the old mode until its small part of the new one has grown, at
/// `k2 (λ_old − λ_new)`: seconds. At its estimator's equilibrium each reading is a
/// Rayleigh quotient of a vector off the null space, an upper bound of λ7, so the lower
/// is the tighter. The pair's order changes where the two are equal: the minimum is
/// continuous. A reading of û's that is not a number is not taken.
pub(crate) fn lower_first([own, second]: [f64; 2]) -> [f64; 2] {
    if second < own {
        [second, own]
    } else {
        [own, second]
    }
}

/// v̂'s estimate of λ7, from its reading `readings[0]` (the normalisation's
/// `(k3/k2)(1 − v̄2)`) and its Rayleigh quotient's interval. At the Kato–Temple end
/// `θ − ε²/(λ̂8 − θ)` of the interval (where the gap is wider than the residual ε; θ
/// without a gap) the estimate is exact for an eigenvector estimate whose error lies along
/// λ8's mode, which is the slowest the power iteration removes: the error of a lagging
/// estimate. θ takes a change of 𝓡̂ at once; the normalisation's reading follows it only
/// as fast as the norm of v̂ and its consensus average settle, and it reads that average
/// through `k3/k2`, which multiplies the consensus's error.
///
/// The end is read from averages, whose consensus error is of first order in v̂'s error
/// (each agent's input to the Rayleigh channel varies at first order, their sum does not),
/// while the interval's width is of second. So the normalisation's reading, the fixed
/// point each agent's own iteration solves, is taken as it is while it lies within a band
/// of the end, and held to the band's edge otherwise: half the residual (first order,
/// [`RESIDUAL_BAND`]), and no less than [`SETTLED_ROUNDINGS`] of the wire's roundings of θ,
/// where a settled θ sits off by the consensus's dead zones. The certificate measures from
/// the estimate, so a held estimate's bound takes in the band. The reading alone without a
/// Rayleigh quotient (the paper's form, or before the consensus has the Gram matrix).
pub(crate) fn kato_temple_estimate(
    quotient: Option<&Quotient>,
    [reading7, lambda8_hat]: [f64; 2],
    wire_rounding: f64,
) -> f64 {
    let Some(&Quotient {
        theta, residual_sq, ..
    }) = quotient
    else {
        return reading7;
    };
    let end = kato_temple_end(theta, residual_sq, lambda8_hat);
    let band =
        (SETTLED_ROUNDINGS * wire_rounding * theta.abs()).max(RESIDUAL_BAND * residual_sq.sqrt());
    // max and min, not clamp: a reading that is not a number gives way to the interval's.
    reading7.max(end - band).min(end + band)
}

/// The band's part in the residual ε. On fixed frameworks with the states exchanged
/// exactly (`tests/convergence_rate.rs`), the end's error was 8× the interval's width; a
/// band of 0.35 ε left the certificate at 99.06 % of a 48-robot lattice's agent-ticks, 0.5 ε
/// at 99.52 %. A wider band hands more of a moving team's transient to the reading: at ε,
/// e_λ rel mean on `blob-48-lamps-push_obstacle-s3` was 3.39 %, at 0.5 ε 2.0 %, with the
/// rounding band alone 1.03 % (its certificate then fails on the fixed frameworks).
const RESIDUAL_BAND: f64 = 0.5;

/// How many of the wire's roundings of θ the band is at least. On a settled 12-robot blob
/// of the suite, 2 left e_λ rel mean at 0.066 %, 4 at 0.032 % (the reading alone: 0.037 %;
/// the end alone: 0.145 %).
const SETTLED_ROUNDINGS: f64 = 4.0;

/// The certificate `b_i ≥ |λ̂7_i − λ7|` from the consensus averages `z` (every one a team
/// sum over n) and v̂'s [`Quotient`] read from them: with `w = v̂ − P v̂` the estimate's
/// part off the null space (`‖P v̂‖²/n = zᵀG⁻¹z` over the six null-space channels), its
/// Rayleigh quotient `θ = v̂ᵀ𝓡̂v̂ / ‖w‖²` bounds λ7 from above, and its residual `ε = ‖𝓡̂w − θw‖ / ‖w‖`
/// ([`certificate_inputs`]) from below: Kato–Temple, `λ7 ≥ θ − ε² / (λ8 − θ)`, with λ̂8 for λ8 while the gap
/// is wider than ε; without a gap (λ̂8 at or under θ: a new weak mode that û found first)
/// λ7 lies under `min(θ, λ̂8)` by at most `ε + |λ̂8 − θ|`. The bound is how far v̂'s
/// `estimate7` ([`kato_temple_estimate`]) is from the far end of that interval, widened
/// by the first-order effect of the position
/// estimate's distortion on λ7 ([`MODEL_ERROR`]: the interval is that of the agents' 𝓡̂,
/// not the truth's), by θ's rounding on the wire (`wire_rounding`, relative) and by
/// `lag_error`, how far λ7 moved while the averages caught up;
/// never under a rounding floor. NaN without a quotient (the paper's form, or before
/// the consensus converged). docs/design/estimation.md.
pub(crate) fn lambda7_bound(
    z: &[f64; CHANNELS],
    quotient: Option<&Quotient>,
    [estimate7, lambda8_hat]: [f64; 2],
    lag_error: f64,
    wire_rounding: f64,
) -> f64 {
    let Some(&Quotient {
        theta,
        off_null,
        residual_sq,
    }) = quotient
    else {
        return f64::NAN;
    };
    let residual = residual_sq.sqrt();
    let gap = lambda8_hat - theta;
    let (lower, upper) = if gap > residual {
        (theta - residual * residual / gap, theta)
    } else {
        let upper = theta.min(lambda8_hat);
        (upper - residual - gap.abs(), upper)
    };
    let model = z[MODEL_ERROR].max(0.0) / off_null;
    // θ's numerator comes through the consensus of the Rayleigh channel, whose
    // neighbours' values the wire rounds: θ is held to that relative rounding.
    let carried = wire_rounding * theta.abs();
    CERTIFICATE_MARGIN * ((estimate7 - lower).max(upper - estimate7).max(0.0) + model + carried)
        + ROUNDING_FLOOR * estimate7.abs()
        + CERTIFICATE_MARGIN * lag_error
}

/// v̂'s Rayleigh quotient as an agent reads it from its averages: what both ends of the
/// certificate's interval, and the estimate read from it, are built on (read once per
/// step, [`quotient`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Quotient {
    /// `θ = v̂ᵀ𝓡̂v̂ / ‖w‖²`.
    pub theta: f64,
    /// `‖w‖²/n`, the mean square of v̂'s part `w = v̂ − P v̂` off the null space.
    pub off_null: f64,
    /// `ε²`, the eigenpair's squared residual `‖𝓡̂w − θw‖² / ‖w‖²`.
    pub residual_sq: f64,
}

/// v̂'s [`Quotient`] from the consensus averages `z`; `None` without a Gram matrix or with
/// no part off the null space.
pub(crate) fn quotient(z: &[f64; CHANNELS], gram: Option<&Gram>) -> Option<Quotient> {
    let (theta, off_null) = rayleigh_quotient(z, gram)?;
    Some(Quotient {
        theta,
        off_null,
        residual_sq: z[RESIDUAL_SQ].max(0.0) / off_null,
    })
}

/// `(θ, ‖w‖²/n)`: the Rayleigh quotient `θ = v̂ᵀ𝓡̂v̂ / ‖w‖²` of the estimate's part `w = v̂ −
/// P v̂` off the null space, and that part's mean square, from the consensus averages;
/// `None` without a Gram matrix or with no part off the null space.
pub(crate) fn rayleigh_quotient(z: &[f64; CHANNELS], gram: Option<&Gram>) -> Option<(f64, f64)> {
    let t = Vector6::from_column_slice(&z[0..6]);
    let off_null = 3.0 * v2_bar(z) - t.dot(&gram?.solve(&t));
    (off_null > V_SQ_FLOOR).then(|| (z[RAYLEIGH] / off_null, off_null))
}

/// This agent's inputs to the certificate's [`RAYLEIGH`] and [`RESIDUAL_SQ`] channels,
/// with `w_i = v̂_i − (P v̂)_i`: the Rayleigh numerator `v̂_i·(𝓡̂v̂)_i`, and the square of its
/// part `(𝓡̂w)_i − θ w_i` of the eigenpair's residual, about the Rayleigh quotient θ of its
/// own averages (λ̂7 where there is none yet).
///
/// The residual's squares, summed through the consensus, give it directly. As the
/// difference `‖𝓡̂v̂‖² − θ v̂ᵀ𝓡̂v̂` of two sums of order λ7² ‖w‖² it is lost to the
/// averages' relative error (`f16` on the wire: 5e-4 of λ7², ε ≈ 0.3 at λ7 = 14, where the
/// true ε is a few hundredths). An offset `δ` common to the agents' θ adds `δ²` to the
/// mean square (the residual errs large, the safe way); their disagreement moves it by at
/// most `2 max|θ_i − θ̄| ε`.
pub(crate) fn certificate_inputs(
    averages: &Averages,
    eigenvector: &Vec3,
    rate: &EigenRate,
    lambda7_hat: f64,
) -> [f64; 2] {
    let theta = rayleigh_quotient(averages.z, averages.gram.as_ref())
        .map_or(lambda7_hat, |(theta, _)| theta);
    [
        eigenvector.dot(&rate.product),
        (rate.product - theta * (eigenvector - rate.projection)).norm_squared(),
    ]
}

/// The factor on the certificate's terms for the error of the consensus averages they
/// are read from (the interval is exact for exact team sums): 1.5 left 1.4 % of a 48-robot
/// lattice's convergence uncovered, 2 none (docs/design/estimation.md).
const CERTIFICATE_MARGIN: f64 = 2.0;

/// Relative rounding of λ̂7 that no bound can go under (a static, converged team's error is
/// a few ulps).
const ROUNDING_FLOOR: f64 = 1e-12;

/// `θ − ε²/(λ̂8 − θ)` where the gap `λ̂8 − θ` is wider than the residual ε, θ otherwise.
fn kato_temple_end(theta: f64, residual_sq: f64, lambda8_hat: f64) -> f64 {
    let gap = lambda8_hat - theta;
    if gap > 0.0 && gap * gap > residual_sq {
        theta - residual_sq / gap
    } else {
        theta
    }
}

#[cfg(test)]
mod tests {
    use messages::{CHANNELS, RAYLEIGH, RESIDUAL_SQ};
    use nalgebra::Matrix3;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    use super::{
        RESIDUAL_BAND, SETTLED_ROUNDINGS, kato_temple_end, kato_temple_estimate, lower_first,
        quotient,
    };
    use crate::eigen::Gram;

    #[test]
    fn the_lower_reading_comes_first_and_a_missing_one_is_passed_over() {
        assert_eq!(lower_first([3.0, 2.5]), [2.5, 3.0]);
        assert_eq!(lower_first([2.5, 3.0]), [2.5, 3.0]);
        let [l7, l8] = lower_first([2.5, f64::NAN]);
        assert_eq!(l7, 2.5);
        assert!(l8.is_nan());
    }

    /// Consensus averages of a team whose estimate `x = Σ c_k v_k` (in the eigenbasis of
    /// 𝓡̂, off the null space, `‖x‖²/n = 1`) has the Rayleigh quotient and squared residual
    /// of `spectrum` and `weights` (`c_k²`): `(z, θ, ε²)`.
    fn averages_of(spectrum: &[f64], weights: &[f64]) -> ([f64; CHANNELS], f64, f64) {
        let total: f64 = weights.iter().sum();
        let theta = spectrum
            .iter()
            .zip(weights)
            .map(|(l, w)| l * w)
            .sum::<f64>()
            / total;
        let residual_sq = spectrum
            .iter()
            .zip(weights)
            .map(|(l, w)| (l - theta).powi(2) * w)
            .sum::<f64>()
            / total;
        let mut z = [0.0; CHANNELS];
        // v̄2 = 1/3 per channel: ‖w‖²/n = 1, nothing in the null space (z[0..6] = 0).
        z[6..9].fill(1.0 / 3.0);
        z[RAYLEIGH] = theta;
        z[RESIDUAL_SQ] = residual_sq;
        (z, theta, residual_sq)
    }

    fn identity_gram() -> Gram {
        Gram::factor(&Matrix3::zeros(), &Matrix3::identity()).expect("the identity factors")
    }

    /// Kato–Temple against the spectrum: for random spectra and estimates, with λ8 given,
    /// the end `θ − ε²/(λ8 − θ)` never lies above λ7 (θ never under it), and it is λ7
    /// exactly where the estimate's error lies along λ8's mode alone.
    #[test]
    fn the_kato_temple_end_is_under_lambda7_and_exact_on_the_next_mode() {
        let mut rng = StdRng::seed_from_u64(7);
        let mut with_gap = 0;
        for _ in 0..5_000 {
            let mut spectrum: Vec<f64> = (0..6).map(|_| rng.random_range(0.1..50.0)).collect();
            spectrum.sort_by(f64::total_cmp);
            let mut weights = vec![1.0];
            weights.extend((1..6).map(|_| rng.random_range(0.0..0.3f64).powi(3)));
            let (_, theta, residual_sq) = averages_of(&spectrum, &weights);
            let (lambda7, lambda8) = (spectrum[0], spectrum[1]);
            let end = kato_temple_end(theta, residual_sq, lambda8);
            assert!(theta >= lambda7 - 1e-12 * lambda7);
            if (lambda8 - theta).powi(2) > residual_sq {
                with_gap += 1;
                assert!(
                    end <= lambda7 * (1.0 + 1e-12),
                    "{end} above lambda7 {lambda7} (theta {theta})"
                );
            } else {
                assert_eq!(end, theta);
            }
        }
        assert!(with_gap > 2_500, "only {with_gap} cases with a gap");
        // Along λ8's mode alone, at c against λ7's: the gap is wider than the residual
        // while c < 1, and then the end is λ7; past that it is θ.
        for c in [1e-3, 0.1, 0.5, 0.9, 2.0] {
            let (_, theta, residual_sq) = averages_of(&[2.0, 3.5, 40.0], &[1.0, c * c, 0.0]);
            let end = kato_temple_end(theta, residual_sq, 3.5);
            let expected = if c < 1.0 { 2.0 } else { theta };
            assert!((end - expected).abs() < 1e-12, "{end} at c = {c}");
        }
    }

    /// The reading stands within the band about the end and is held to its edge outside:
    /// the band is the wire's roundings where the residual is small, half the residual
    /// where it is not.
    #[test]
    fn a_reading_within_the_band_is_taken_as_it_is_and_held_to_it_outside() {
        let gram = identity_gram();
        let (u, lambda8) = (1.0 / 2048.0, 3.5);
        for (contamination, rounding_band) in [(1e-8, true), (0.01, false)] {
            let (z, theta, residual_sq) = averages_of(&[2.0, lambda8], &[1.0, contamination]);
            let end = kato_temple_end(theta, residual_sq, lambda8);
            assert!((end - 2.0).abs() < 1e-9);
            let band = if rounding_band {
                SETTLED_ROUNDINGS * u * theta
            } else {
                RESIDUAL_BAND * residual_sq.sqrt()
            };
            assert!(band >= SETTLED_ROUNDINGS * u * theta);
            assert!(band >= RESIDUAL_BAND * residual_sq.sqrt());
            let read = quotient(&z, Some(&gram));
            let estimate = |reading| kato_temple_estimate(read.as_ref(), [reading, lambda8], u);
            assert_eq!(estimate(end + 0.5 * band), end + 0.5 * band);
            assert!((estimate(end + 0.5) - (end + band)).abs() < 1e-12);
            assert!((estimate(end - 0.5) - (end - band)).abs() < 1e-12);
            assert!((estimate(f64::NAN) - (end - band)).abs() < 1e-12);
        }
        // Without a Gram matrix there is no interval: the reading stands.
        let (z, _, _) = averages_of(&[2.0, lambda8], &[1.0, 0.01]);
        assert_eq!(
            kato_temple_estimate(quotient(&z, None).as_ref(), [2.5, lambda8], u),
            2.5
        );
    }
}
