//! The run's figures, each formula written once: per logged instant
//! ([`instant_figures`]) and accumulated over the run ([`Accumulator`]). The recorder
//! feeds them live; `swarm report` feeds them from the CSVs and gets the same numbers.

use messages::Vec3;

use crate::summary::{max, mean, percentile};

/// What one agent broadcast, as the figures need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// `p̂_i` in the common frame.
    pub position: Vec3,
    pub lambda7_hat: f64,
}

/// One logged instant: the truth, and the estimates of the agents alive then.
#[derive(Debug, Clone, Copy)]
pub struct InstantInput<'a> {
    pub time: f64,
    /// True λ7 and λ8 of the live team's weighted framework.
    pub lambda7: f64,
    pub lambda8: f64,
    /// Real quadrotor positions and their reference points, every robot.
    pub positions: &'a [Vec3],
    pub references: &'a [Vec3],
    /// Per agent id: alive (its process; always in one-process runs) and its estimate.
    pub live: &'a [bool],
    pub estimates: &'a [Option<Estimate>],
    /// The special agent (the common origin).
    pub special: usize,
}

/// The figures of one logged instant.
#[derive(Debug, Clone, PartialEq)]
pub struct InstantFigures {
    /// `e_λ = mean_i |λ7 − λ̂7_i|` over live agents (eq. 35), and `e_λ / λ7`.
    pub e_lambda: f64,
    pub e_lambda_rel: f64,
    /// The common origin: the special agent, or the first live agent once it is gone.
    pub origin: Option<usize>,
    /// Per agent id: `‖(p̂_i − p̂_c) − (p_i − p_c)‖`, for live agents other than the origin.
    pub position_errors: Vec<Option<f64>>,
    /// `mean_i ‖p_i − p_i,real‖` over every robot (eq. 36).
    pub tracking_error: f64,
}

impl InstantFigures {
    fn position_error_values(&self) -> Vec<f64> {
        self.position_errors.iter().flatten().copied().collect()
    }
}

/// The figures of one logged instant (pure: the same inputs give the same numbers).
pub fn instant_figures(input: &InstantInput) -> InstantFigures {
    let n = input.positions.len();
    let live: Vec<usize> = (0..n).filter(|&i| input.live[i]).collect();
    let estimate = |i: usize| input.estimates.get(i).copied().flatten();
    let e_lambda = mean(
        &live
            .iter()
            .filter_map(|&i| estimate(i))
            .map(|e| (input.lambda7 - e.lambda7_hat).abs())
            .collect::<Vec<_>>(),
    );
    let origin = if input.live.get(input.special) == Some(&true) {
        Some(input.special)
    } else {
        live.first().copied()
    };
    let position_errors = (0..n)
        .map(|i| {
            let c = origin?;
            if i == c || !input.live[i] {
                return None;
            }
            let estimated = estimate(i)?.position - estimate(c)?.position;
            let real = input.positions[i] - input.positions[c];
            Some((estimated - real).norm())
        })
        .collect();
    let tracking_error = mean(
        &input
            .references
            .iter()
            .zip(input.positions)
            .map(|(r, p)| (r - p).norm())
            .collect::<Vec<_>>(),
    );
    InstantFigures {
        e_lambda,
        e_lambda_rel: e_lambda / input.lambda7,
        origin,
        position_errors,
        tracking_error,
    }
}

/// The run's figures accumulated over its logged instants. Estimator figures count
/// after the warm-up only.
#[derive(Debug, Clone)]
pub struct Accumulator {
    warmup: f64,
    lambda_min: f64,
    lambda7: Vec<f64>,
    gap: Vec<f64>,
    e_lambda: Vec<f64>,
    e_lambda_rel: Vec<f64>,
    position_error: Vec<f64>,
    position_error_max: f64,
    tracking_error: Vec<f64>,
    tracking_error_max: f64,
}

/// What an [`Accumulator`] gives at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccumulatedFigures {
    pub lambda7_min: f64,
    pub lambda7_below_min_fraction: f64,
    pub lambda_gap_min: f64,
    pub e_lambda_mean: f64,
    pub e_lambda_p95: f64,
    pub e_lambda_rel_mean: f64,
    pub e_lambda_rel_p95: f64,
    pub position_error_mean: f64,
    pub position_error_max: f64,
    pub tracking_error_mean: f64,
    pub tracking_error_max: f64,
}

impl Accumulator {
    pub fn new(warmup: f64, lambda_min: f64) -> Self {
        Self {
            warmup,
            lambda_min,
            lambda7: Vec::new(),
            gap: Vec::new(),
            e_lambda: Vec::new(),
            e_lambda_rel: Vec::new(),
            position_error: Vec::new(),
            position_error_max: f64::NAN,
            tracking_error: Vec::new(),
            tracking_error_max: f64::NAN,
        }
    }

    pub fn push(&mut self, input: &InstantInput, figures: &InstantFigures) {
        self.lambda7.push(input.lambda7);
        self.gap.push(input.lambda8 - input.lambda7);
        self.tracking_error.push(figures.tracking_error);
        self.tracking_error_max = self.tracking_error_max.max(figures.tracking_error);
        if input.time >= self.warmup {
            let errors = figures.position_error_values();
            self.e_lambda.push(figures.e_lambda);
            self.e_lambda_rel.push(figures.e_lambda_rel);
            self.position_error.push(mean(&errors));
            self.position_error_max = self.position_error_max.max(max(&errors));
        }
    }

    pub fn finish(&self) -> AccumulatedFigures {
        let below = self
            .lambda7
            .iter()
            .filter(|&&l| l <= self.lambda_min)
            .count();
        AccumulatedFigures {
            lambda7_min: self.lambda7.iter().copied().fold(f64::INFINITY, f64::min),
            lambda7_below_min_fraction: below as f64 / self.lambda7.len().max(1) as f64,
            lambda_gap_min: self.gap.iter().copied().fold(f64::INFINITY, f64::min),
            e_lambda_mean: mean(&self.e_lambda),
            e_lambda_p95: percentile(&self.e_lambda, 0.95),
            e_lambda_rel_mean: mean(&self.e_lambda_rel),
            e_lambda_rel_p95: percentile(&self.e_lambda_rel, 0.95),
            position_error_mean: mean(&self.position_error),
            position_error_max: self.position_error_max,
            tracking_error_mean: mean(&self.tracking_error),
            tracking_error_max: self.tracking_error_max,
        }
    }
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
