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
    /// `λ̂8_i` (NaN where a run directory has none, e.g. written before λ8 was estimated).
    pub lambda8_hat: f64,
    /// `b_i`, the agent's certificate on `|λ̂7_i − λ7|` (NaN where it has none).
    pub lambda7_bound: f64,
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
    /// `potential.lambda_min`: where λ7 is below [`REL_DEFINED_SHARE`] of it, the
    /// relative error is not defined.
    pub lambda_min: f64,
}

/// `e_λ / λ7` is defined at the instants where the true λ7 is above this share of λmin:
/// below it the team has lost its rigidity (a failure of its own, `rigidity_lost`), and a
/// ratio to a λ7 near zero (1e15 % after a kill) says nothing of the estimator.
pub const REL_DEFINED_SHARE: f64 = 0.1;

/// The figures of one logged instant.
#[derive(Debug, Clone, PartialEq)]
pub struct InstantFigures {
    /// `e_λ = mean_i |λ7 − λ̂7_i|` over live agents (eq. 35), and `e_λ / λ7` (NaN where λ7
    /// is below [`REL_DEFINED_SHARE`] of λmin).
    pub e_lambda: f64,
    pub e_lambda_rel: f64,
    /// `mean_i |λ8 − λ̂8_i| / λ8` over live agents with a finite λ̂8 (NaN without any).
    pub e_lambda8_rel: f64,
    /// The common origin: the special agent, or the first live agent once it is gone.
    pub origin: Option<usize>,
    /// Per agent id: `‖(p̂_i − p̂_c) − (p_i − p_c)‖`, for live agents other than the origin.
    pub position_errors: Vec<Option<f64>>,
    /// `mean_i ‖p_i − p_i,real‖` over every robot (eq. 36).
    pub tracking_error: f64,
    /// Per live agent with an estimate: `(|λ̂7_i − λ7|, b_i)`.
    pub certificates: Vec<(f64, f64)>,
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
    let e_lambda8 = mean(
        &live
            .iter()
            .filter_map(|&i| estimate(i))
            .filter(|e| e.lambda8_hat.is_finite())
            .map(|e| (input.lambda8 - e.lambda8_hat).abs())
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
    let certificates = live
        .iter()
        .filter_map(|&i| estimate(i))
        .map(|e| ((input.lambda7 - e.lambda7_hat).abs(), e.lambda7_bound))
        .collect();
    InstantFigures {
        certificates,
        e_lambda,
        e_lambda_rel: if input.lambda7 > REL_DEFINED_SHARE * input.lambda_min {
            e_lambda / input.lambda7
        } else {
            f64::NAN
        },
        e_lambda8_rel: e_lambda8 / input.lambda8,
        origin,
        position_errors,
        tracking_error,
    }
}

/// How the robots moved, from their real positions at the logged instants.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFigures {
    /// Median and max over robots of the oscillation index (see [`oscillation_index`]).
    pub oscillation_median: f64,
    pub oscillation_max: f64,
    /// Distance between the team's centroid at the first and at the last logged instant, m.
    pub centroid_displacement: f64,
    /// Per robot, the distance between its first and last logged positions, m.
    pub displacements: Vec<f64>,
}

impl MotionFigures {
    /// `follow_ratio`: the centroid's displacement over the mean displacement of the
    /// `operated` robots; NaN without operators or when they did not move (1 cm).
    pub fn follow_ratio(&self, operated: &[usize]) -> f64 {
        let mean = self.operated_displacement(operated);
        if mean.is_nan() || mean < 0.01 {
            f64::NAN
        } else {
            self.centroid_displacement / mean
        }
    }

    /// The mean displacement of the `operated` robots, m (NaN without any).
    pub fn operated_displacement(&self, operated: &[usize]) -> f64 {
        let moved: Vec<f64> = operated
            .iter()
            .filter_map(|&i| self.displacements.get(i).copied())
            .collect();
        if moved.is_empty() {
            f64::NAN
        } else {
            moved.iter().sum::<f64>() / moved.len() as f64
        }
    }
}

/// Window of the moving average that [`oscillation_index`] compares a path with, s.
pub const OSCILLATION_WINDOW_S: f64 = 2.0;

/// A path smoothed with a centred moving average of `radius` samples either side; near
/// the ends the window shrinks symmetrically, so the end points stay and a straight
/// path at any speed is left as it is.
pub fn centred_moving_average(path: &[Vec3], radius: usize) -> Vec<Vec3> {
    let n = path.len();
    (0..n)
        .map(|k| {
            let r = radius.min(k).min(n - 1 - k);
            let sum: Vec3 = path[k - r..=k + r].iter().sum();
            sum / (2 * r + 1) as f64
        })
        .collect()
}

fn path_length(path: &[Vec3]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// `(L − L_s) / max(L_s, 1 m)`: how much farther a robot flew than its own path smoothed
/// with a centred [`OSCILLATION_WINDOW_S`] moving average (`L` the length of the path
/// sampled at `sample_hz`, `L_s` that of the smoothed one). 0 for a straight or smooth
/// path; a robot that pulses back and forth scores its extra distance per metre.
pub fn oscillation_index(path: &[Vec3], sample_hz: f64) -> f64 {
    let radius = (OSCILLATION_WINDOW_S * sample_hz / 2.0).round() as usize;
    let smoothed = path_length(&centred_moving_average(path, radius));
    (path_length(path) - smoothed) / smoothed.max(1.0)
}

/// The motion figures of `paths[i]` (robot i's real positions at the logged instants).
pub fn motion_figures(paths: &[Vec<Vec3>], sample_hz: f64) -> MotionFigures {
    let mut indices: Vec<f64> = paths
        .iter()
        .filter(|p| p.len() >= 2)
        .map(|p| oscillation_index(p, sample_hz))
        .collect();
    indices.sort_by(f64::total_cmp);
    let median = match indices.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => indices[n / 2],
        n => 0.5 * (indices[n / 2 - 1] + indices[n / 2]),
    };
    let centroid = |k: usize| -> Option<Vec3> {
        let points: Vec<Vec3> = paths.iter().filter_map(|p| p.get(k).copied()).collect();
        (!points.is_empty()).then(|| points.iter().sum::<Vec3>() / points.len() as f64)
    };
    let last = paths.iter().map(Vec::len).min().unwrap_or(0);
    let centroid_displacement = match (centroid(0), last.checked_sub(1).and_then(centroid)) {
        (Some(a), Some(b)) => (b - a).norm(),
        _ => f64::NAN,
    };
    MotionFigures {
        oscillation_median: median,
        oscillation_max: indices.last().copied().unwrap_or(f64::NAN),
        centroid_displacement,
        displacements: paths
            .iter()
            .map(|p| match (p.first(), p.last()) {
                (Some(a), Some(b)) => (b - a).norm(),
                _ => f64::NAN,
            })
            .collect(),
    }
}

/// A λ8 − λ7 gap below this share of λ7 counts as "λ7 meeting λ8" (its gradient then
/// unreliable).
pub const SMALL_GAP_SHARE: f64 = 0.05;

/// The live team at a logged instant `time`, from the run's events strictly before it:
/// agents whose process is alive (a death ends it, a rejoin starts it again) and whose
/// robot is not held at hover longer than their team mates take to count them gone
/// ([`messages::MEMBER_TIMEOUT_S`]). The recorder and `swarm report` both use it.
pub fn live_team(events: &[messages::events::Event], n: usize, time: f64) -> Vec<bool> {
    use messages::events::EventKind;
    let mut alive = vec![true; n];
    let mut held: Vec<Option<f64>> = vec![None; n];
    for e in events.iter().filter(|e| e.time < time) {
        match e.kind {
            EventKind::AgentDied { agent } if agent < n => {
                alive[agent] = false;
                held[agent] = None;
            }
            EventKind::AgentRejoined { agent } if agent < n => alive[agent] = true,
            EventKind::CommandsStalled { agent } if agent < n => held[agent] = Some(e.time),
            EventKind::CommandsResumed { agent } if agent < n => held[agent] = None,
            _ => {}
        }
    }
    alive
        .iter()
        .zip(&held)
        .map(|(&a, h)| a && h.is_none_or(|t| time - t <= messages::MEMBER_TIMEOUT_S + 1e-9))
        .collect()
}

/// An error of λ̂7 below this share of λ7 is rounding (a static, converged team): the
/// certificate's looseness is measured where there is an error to bound.
pub const CERTIFIED_ERROR_FLOOR: f64 = 1e-9;

/// The estimate counts as converged once `e_λ / λ7` is under this (the estimation issue
/// asks for it within 5 s of the start).
pub const CONVERGED_E_LAMBDA_REL: f64 = 0.05;

/// Below this true λ7 the live team is not rigid: there is no rigidity eigenvalue to
/// estimate, and e_λ / λ7 would only measure the division.
pub const RIGID_LAMBDA7_FLOOR: f64 = 1e-6;

/// The run's figures accumulated over its logged instants. Estimator figures count
/// after the warm-up only; the e_λ figures only where the live team is rigid.
#[derive(Debug, Clone)]
pub struct Accumulator {
    warmup: f64,
    lambda_min: f64,
    log_hz: f64,
    /// Per robot, its real position at every logged instant.
    paths: Vec<Vec<Vec3>>,
    times: Vec<f64>,
    lambda7: Vec<f64>,
    gap: Vec<f64>,
    e_lambda: Vec<f64>,
    e_lambda_rel: Vec<f64>,
    e_lambda8_rel: Vec<f64>,
    position_error: Vec<f64>,
    position_error_max: f64,
    tracking_error: Vec<f64>,
    tracking_error_max: f64,
    /// Agent-instants after the warm-up where the team is rigid: how many, how many with
    /// `|λ̂7_i − λ7| ≤ b_i` (a NaN bound holds nothing), and `b_i / |λ̂7_i − λ7|` where
    /// the error is above [`CERTIFIED_ERROR_FLOOR`].
    certificate_count: usize,
    certificate_held: usize,
    certificate_ratios: Vec<f64>,
    /// The first logged instant with `e_λ / λ7` under [`CONVERGED_E_LAMBDA_REL`].
    e_lambda_converged_s: f64,
}

/// What an [`Accumulator`] gives at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct AccumulatedFigures {
    pub lambda7_min: f64,
    pub lambda7_below_min_fraction: f64,
    pub lambda_gap_min: f64,
    pub e_lambda_mean: f64,
    pub e_lambda_p95: f64,
    pub e_lambda_rel_mean: f64,
    pub e_lambda_rel_p95: f64,
    pub e_lambda8_rel_mean: f64,
    pub e_lambda8_rel_p95: f64,
    pub position_error_mean: f64,
    pub position_error_max: f64,
    pub tracking_error_mean: f64,
    pub tracking_error_max: f64,
    /// Share of logged instants with `λ8 − λ7 < SMALL_GAP_SHARE · λ7`.
    pub lambda_gap_small_fraction: f64,
    pub motion: MotionFigures,
    /// Each stretch of logged instants with true λ7 ≤ λmin: `[first such instant, first
    /// instant back above]` (the last instant when the run ends below).
    pub below_min: Vec<[f64; 2]>,
    /// Whether the run ends with true λ7 ≤ λmin: its last stretch never came back.
    pub ends_below_min: bool,
    /// Share of agent-instants (after the warm-up, the team rigid) at which the agent's
    /// certificate held, `|λ̂7_i − λ7| ≤ b_i` (NaN without any).
    pub certificate_coverage: f64,
    /// Median of `b_i / |λ̂7_i − λ7|` over the same agent-instants with an error above
    /// [`CERTIFIED_ERROR_FLOOR`] (how loose the certificate is).
    pub certificate_ratio_median: f64,
    /// The first logged instant, warm-up included, at which `e_λ / λ7` is under
    /// [`CONVERGED_E_LAMBDA_REL`], s (NaN if never): how soon the estimate is usable.
    pub e_lambda_converged_s: f64,
}

impl Accumulator {
    pub fn new(warmup: f64, lambda_min: f64, log_hz: f64) -> Self {
        Self {
            warmup,
            lambda_min,
            log_hz,
            paths: Vec::new(),
            times: Vec::new(),
            lambda7: Vec::new(),
            gap: Vec::new(),
            e_lambda: Vec::new(),
            e_lambda_rel: Vec::new(),
            e_lambda8_rel: Vec::new(),
            position_error: Vec::new(),
            position_error_max: f64::NAN,
            tracking_error: Vec::new(),
            tracking_error_max: f64::NAN,
            certificate_count: 0,
            certificate_held: 0,
            certificate_ratios: Vec::new(),
            e_lambda_converged_s: f64::NAN,
        }
    }

    pub fn push(&mut self, input: &InstantInput, figures: &InstantFigures) {
        if self.paths.len() < input.positions.len() {
            self.paths.resize(input.positions.len(), Vec::new());
        }
        for (path, p) in self.paths.iter_mut().zip(input.positions) {
            path.push(*p);
        }
        self.times.push(input.time);
        self.lambda7.push(input.lambda7);
        self.gap.push(input.lambda8 - input.lambda7);
        self.tracking_error.push(figures.tracking_error);
        self.tracking_error_max = self.tracking_error_max.max(figures.tracking_error);
        // NaN (λ7 too small for a relative error) is not under the threshold.
        if self.e_lambda_converged_s.is_nan() && figures.e_lambda_rel < CONVERGED_E_LAMBDA_REL {
            self.e_lambda_converged_s = input.time;
        }
        if input.time >= self.warmup {
            let errors = figures.position_error_values();
            if input.lambda7 > RIGID_LAMBDA7_FLOOR {
                self.e_lambda.push(figures.e_lambda);
                if !figures.e_lambda_rel.is_nan() {
                    self.e_lambda_rel.push(figures.e_lambda_rel);
                }
                if figures.e_lambda8_rel.is_finite() {
                    self.e_lambda8_rel.push(figures.e_lambda8_rel);
                }
                for &(error, bound) in &figures.certificates {
                    self.certificate_count += 1;
                    self.certificate_held += usize::from(error <= bound);
                    if error > CERTIFIED_ERROR_FLOOR * input.lambda7 && bound.is_finite() {
                        self.certificate_ratios.push(bound / error);
                    }
                }
            }
            self.position_error.push(mean(&errors));
            self.position_error_max = self.position_error_max.max(max(&errors));
        }
    }

    pub fn finish(&self) -> AccumulatedFigures {
        let share = |hits: usize| hits as f64 / self.lambda7.len().max(1) as f64;
        let below = self
            .lambda7
            .iter()
            .filter(|&&l| l <= self.lambda_min)
            .count();
        let small_gaps = self
            .lambda7
            .iter()
            .zip(&self.gap)
            .filter(|&(l7, gap)| *gap < SMALL_GAP_SHARE * l7)
            .count();
        AccumulatedFigures {
            lambda7_min: self.lambda7.iter().copied().fold(f64::INFINITY, f64::min),
            lambda7_below_min_fraction: share(below),
            lambda_gap_min: self.gap.iter().copied().fold(f64::INFINITY, f64::min),
            e_lambda_mean: mean(&self.e_lambda),
            e_lambda_p95: percentile(&self.e_lambda, 0.95),
            e_lambda_rel_mean: mean(&self.e_lambda_rel),
            e_lambda_rel_p95: percentile(&self.e_lambda_rel, 0.95),
            e_lambda8_rel_mean: mean(&self.e_lambda8_rel),
            e_lambda8_rel_p95: percentile(&self.e_lambda8_rel, 0.95),
            position_error_mean: mean(&self.position_error),
            position_error_max: self.position_error_max,
            tracking_error_mean: mean(&self.tracking_error),
            tracking_error_max: self.tracking_error_max,
            lambda_gap_small_fraction: share(small_gaps),
            motion: motion_figures(&self.paths, self.log_hz),
            below_min: self.below_min_intervals(),
            ends_below_min: self.lambda7.last().is_some_and(|&l| l <= self.lambda_min),
            certificate_coverage: if self.certificate_count == 0 {
                f64::NAN
            } else {
                self.certificate_held as f64 / self.certificate_count as f64
            },
            certificate_ratio_median: percentile(&self.certificate_ratios, 0.5),
            e_lambda_converged_s: self.e_lambda_converged_s,
        }
    }

    fn below_min_intervals(&self) -> Vec<[f64; 2]> {
        let mut intervals = Vec::new();
        let mut start = None;
        for (&t, &l) in self.times.iter().zip(&self.lambda7) {
            match (start, l <= self.lambda_min) {
                (None, true) => start = Some(t),
                (Some(s), false) => {
                    intervals.push([s, t]);
                    start = None;
                }
                _ => {}
            }
        }
        if let (Some(s), Some(&end)) = (start, self.times.last()) {
            intervals.push([s, end]);
        }
        intervals
    }
}

pub use rigidity::min_pair_distance;
