use messages::events::{Event, EventKind, LinkLoss};
use serde::{Deserialize, Serialize};

use crate::ExitReason;
use crate::metrics::AccumulatedFigures;

/// The run's figures, written as `summary.json`. Estimator figures (e_λ, position error)
/// are over logged instants after the warm-up; the rest over the whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub seed: u64,
    pub estimator: String,
    pub completed: bool,
    /// `completed`, `stopped` (Ctrl-C) or `diverged at t = … s`.
    pub exit_reason: String,
    /// How the run ended, as a kind (`exit_reason` in words).
    #[serde(default)]
    pub exit: crate::RunEnd,
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda_min: f64,
    /// Smallest true λ7 at the logged instants.
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda7_min: f64,
    /// Fraction of logged instants with true λ7 ≤ λmin.
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda7_below_min_fraction: f64,
    /// Smallest λ8 − λ7.
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda_gap_min: f64,
    /// Share of logged instants with λ8 − λ7 < 0.05·λ7 (λ7 meeting λ8).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub lambda_gap_small_fraction: f64,
    /// Per robot: (real path length − length of the path smoothed with a centred 2 s
    /// moving average) / max(smoothed length, 1 m); median and max over robots.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub oscillation_median: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub oscillation_max: f64,
    /// How far the team's centroid moved from the first to the last logged instant, m.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub centroid_displacement: f64,
    /// The centroid's displacement over the mean displacement of the operated robots
    /// (how much of the team follows its operators); null without operators, or when
    /// they did not move.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub follow_ratio: f64,
    /// The centroid's mean speed after the warm-up (displacement over the time), m/s.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub team_speed: f64,
    /// The same for the operated robots (their mean displacement over the time), m/s:
    /// what the operators' commands achieved, to compare `team_speed` with.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub operated_speed: f64,
    /// Mean of `e_λ = mean_i |λ7 − λ̂7_i|` (eq. 35).
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_p95: f64,
    /// `e_λ / λ7`, mean and 95th percentile.
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_rel_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_rel_p95: f64,
    /// `mean_i |λ8 − λ̂8_i| / λ8` (the agents' deflated second iteration), mean and 95th
    /// percentile over logged instants after the warm-up.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub e_lambda8_rel_mean: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub e_lambda8_rel_p95: f64,
    /// The agents' certificates: the share of agent-instants after the warm-up at which
    /// `|λ̂7_i − λ7| ≤ b_i`, and the median of `b_i / |λ̂7_i − λ7|`.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub certificate_coverage: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub certificate_ratio_median: f64,
    /// The first logged instant at which `e_λ / λ7` is under 5 %, s (NaN if never).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub e_lambda_converged_s: f64,
    /// `‖(p̂_i − p̂_c) − (p_i − p_c)‖` over agents i ≠ c (c the special agent), metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub position_error_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub position_error_max: f64,
    /// `mean_i ‖p_i − p_i,real‖` (eq. 36), metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub tracking_error_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub tracking_error_max: f64,
    /// Smallest distance between two robots at any tick, metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub min_pair_distance: f64,
    pub collisions: u64,
    pub edges_min: u64,
    pub edges_max: u64,
    pub edge_losses: u64,
    /// Edge losses by cause: out of range, line of sight occluded.
    #[serde(default)]
    pub edge_losses_range: u64,
    #[serde(default)]
    pub edge_losses_occlusion: u64,
    pub edge_gains: u64,
    /// Simulated seconds.
    #[serde(deserialize_with = "nan_if_null")]
    pub duration_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub wall_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub realtime_factor: f64,
    /// What went wrong in a run that ran to its end: `rigidity_lost` (true λ7 ≤ λmin at a
    /// logged instant), `collision`, `estimate_diverged` (e_λ rel p95 above
    /// [`ESTIMATE_DIVERGED_REL`] or a non-finite estimator figure). Empty for a sound run;
    /// `swarm sim`, `swarm report` and world-sim then exit with status 5.
    #[serde(default)]
    pub failures: Vec<Failure>,
    /// Every stretch of the run with true λ7 ≤ λmin: when it began and ended, and whether
    /// it began within [`RECOVERY_ONSET_S`] of a change
    /// of the live team (an agent died, rejoined, stalled or resumed) and ended within
    /// [`RECOVERY_LIMIT_S`], back above λmin before the run ended: a bounded recovery, not a
    /// failure. Any other dip — one the run ends in, too: the team its faults left was
    /// not rigid — is `rigidity_lost`.
    #[serde(default)]
    pub recoveries: Vec<Recovery>,
    /// The longest dip of `recoveries`, seconds (0 without any).
    #[serde(default)]
    pub recovery_longest_s: f64,
    /// The bytes of the largest state broadcast of the run (the special agent's, with its
    /// anchors), as the compact layout on the wire carries it.
    #[serde(default)]
    pub state_message_bytes: u64,
    /// What one robot sends: `state_message_bytes` times the broadcast rate, B/s.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub comms_bytes_per_robot_per_s: f64,
    /// The run's `[comms]` table; absent on the ideal channel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comms: Option<scenario::Comms>,
    /// Only for multi-process runs.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub messages: Option<MessageStats>,
}

/// One stretch of a run with true λ7 ≤ λmin ([`Summary::recoveries`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recovery {
    pub start_s: f64,
    pub end_s: f64,
    pub length_s: f64,
    /// Began within [`RECOVERY_ONSET_S`] after a change of the live team, lasted at most
    /// [`RECOVERY_LIMIT_S`] and ended before the run did.
    pub after_team_change: bool,
}

/// A dip below λmin that begins this soon after the live team changed is that change's
/// consequence (the estimate needs a few tenths of a second to see the new team).
pub const RECOVERY_ONSET_S: f64 = 1.0;
/// The longest dip below λmin after a team change that still counts as a bounded
/// recovery.
pub const RECOVERY_LIMIT_S: f64 = 10.0;

/// The dips of `below_min`, the last one still open at the run's end when `ends_below`.
fn recoveries(below_min: &[[f64; 2]], team_changes: &[f64], ends_below: bool) -> Vec<Recovery> {
    let last = below_min.len().checked_sub(1);
    below_min
        .iter()
        .enumerate()
        .map(|(k, &[start, end])| {
            let open = ends_below && Some(k) == last;
            // To the µs of the CSVs, so that `swarm report` reads back the same figures.
            let micro = |t: f64| (t * 1e6).round() / 1e6;
            let (start_s, end_s) = (micro(start), micro(end));
            let length_s = micro(end_s - start_s);
            let caused = team_changes
                .iter()
                .any(|&t| t <= start_s + 1e-9 && start_s - t <= RECOVERY_ONSET_S);
            Recovery {
                start_s,
                end_s,
                length_s,
                after_team_change: caused && length_s <= RECOVERY_LIMIT_S && !open,
            }
        })
        .collect()
}

/// An estimate off by ten times λ7 itself at 5 % of the logged instants has run away: the
/// run's estimate diverged. (An agent that estimates nothing, λ̂ = 0, is off by exactly
/// λ7: useless, but not diverging.)
pub const ESTIMATE_DIVERGED_REL: f64 = 10.0;

/// The exit status of a run whose summary records a failure (`Summary::failures`).
pub const EXIT_RUN_UNSOUND: u8 = 5;

/// What went wrong in a run that ran to its end (`summary.json`'s `failures`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// True λ7 ≤ λmin at a logged instant, not a bounded recovery after a team change.
    RigidityLost,
    /// Two robots, or a robot and an obstacle, closer than the collision distance.
    Collision,
    /// e_λ rel p95 above [`ESTIMATE_DIVERGED_REL`], or a non-finite estimator figure.
    EstimateDiverged,
}

impl Failure {
    /// Its name in `summary.json`, the batch tables and the CSVs.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::RigidityLost => "rigidity_lost",
            Self::Collision => "collision",
            Self::EstimateDiverged => "estimate_diverged",
        }
    }
}

/// Failures' names joined by `separator` (the tables' cells).
pub fn join_failures(failures: &[Failure], separator: &str) -> String {
    failures
        .iter()
        .map(|f| f.as_str())
        .collect::<Vec<_>>()
        .join(separator)
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Summary {
    /// The failures of a run with these figures (see [`Summary::failures`]).
    fn failures_of(&self) -> Vec<Failure> {
        let mut failures = Vec::new();
        let recovered = self
            .recoveries
            .iter()
            .filter(|r| r.after_team_change)
            .count();
        let dips = self.recoveries.len();
        if self.lambda7_below_min_fraction > 0.0 && (dips == 0 || recovered < dips) {
            failures.push(Failure::RigidityLost);
        }
        if self.collisions > 0 {
            failures.push(Failure::Collision);
        }
        // NaN means no instant after the warm-up (a short run); infinity a blown estimate.
        let blown = |x: f64| x.is_infinite() || x > ESTIMATE_DIVERGED_REL;
        if blown(self.e_lambda_rel_p95) || self.position_error_max.is_infinite() {
            failures.push(Failure::EstimateDiverged);
        }
        failures
    }

    /// One loud line naming each failure with its figure, or `None` for a sound run.
    pub fn failure_line(&self) -> Option<String> {
        if self.failures.is_empty() {
            return None;
        }
        let parts: Vec<String> = self
            .failures
            .iter()
            .map(|f| match f {
                Failure::RigidityLost => format!(
                    "RIGIDITY LOST: true lambda7 min {:.3} <= lambda_min {} for {:.1}% of the run{}",
                    self.lambda7_min,
                    self.lambda_min,
                    100.0 * self.lambda7_below_min_fraction,
                    self.recoveries
                        .iter()
                        .find(|r| !r.after_team_change)
                        .map_or(String::new(), |r| format!(
                            " (from t = {:.2} s for {:.2} s, not a bounded recovery after a team change)",
                            r.start_s, r.length_s
                        ))
                ),
                Failure::Collision => format!(
                    "COLLISION: {} (min pair distance {:.3} m)",
                    self.collisions, self.min_pair_distance
                ),
                Failure::EstimateDiverged => format!(
                    "ESTIMATE DIVERGED: e_lambda rel p95 {:.3e} (limit {ESTIMATE_DIVERGED_REL})",
                    self.e_lambda_rel_p95
                ),
            })
            .collect();
        Some(format!("{}: {}", self.scenario, parts.join("; ")))
    }
}

/// Message figures of a multi-process run (world-sim's view).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MessageStats {
    /// Agent ticks for which a command never arrived (realtime; lockstep waits).
    pub messages_dropped: u64,
    /// Commands that arrived after the tick they belong to had been applied.
    pub messages_late: u64,
    /// 99th percentile of |Δt − period| between world-sim's loop wake-ups, µs (realtime;
    /// 0 in lockstep).
    pub loop_jitter_p99_us: f64,
    pub loop_jitter_p50_us: f64,
    /// A run across hosts: every direction of its bridges' links, as the receiving bridge
    /// counted it (`swarm bridge`); absent on one host.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bridge_links: Vec<BridgeLinkStats>,
}

/// One direction of a bridge link (`bridge_links` in `summary.json`): messages received
/// from `from` at `to`, sequence numbers that never arrived, and the one-way latency
/// (receiver's wall clock minus sender's; exact on one machine, as good as the hosts'
/// clock synchronisation across machines).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BridgeLinkStats {
    pub from: String,
    pub to: String,
    pub messages: u64,
    pub lost: u64,
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    pub latency_max_us: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// A figure with no samples (e.g. a run stopped during the warm-up) is NaN, which JSON
/// writes as `null`; read it back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
}

/// Mean of the values (NaN for none).
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// Nearest-rank percentile `q ∈ (0, 1]` (NaN for none).
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

pub(crate) fn max(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::NAN, f64::max)
}

/// The figures counted from the run's events and per-tick observations.
#[derive(Debug, Clone, PartialEq)]
pub struct RunCounts {
    pub min_pair_distance: f64,
    pub edges_min: u64,
    pub edges_max: u64,
    pub collisions: u64,
    pub edge_losses: u64,
    pub edge_losses_range: u64,
    pub edge_losses_occlusion: u64,
    pub edge_gains: u64,
    /// When the live team changed: an agent died, rejoined, stalled or resumed.
    pub team_changes: Vec<f64>,
}

impl RunCounts {
    /// Counts of the events; the distance and edge-count figures are the caller's.
    pub fn from_events(events: &[Event], min_pair_distance: f64, edges: (u64, u64)) -> Self {
        let count =
            |f: &dyn Fn(&EventKind) -> bool| events.iter().filter(|e| f(&e.kind)).count() as u64;
        Self {
            min_pair_distance,
            edges_min: edges.0,
            edges_max: edges.1,
            collisions: count(&|k| *k == EventKind::Collision),
            edge_losses: count(&|k| matches!(k, EventKind::EdgeLost { .. })),
            edge_losses_range: count(&|k| {
                matches!(
                    k,
                    EventKind::EdgeLost {
                        cause: LinkLoss::Range,
                        ..
                    }
                )
            }),
            edge_losses_occlusion: count(&|k| {
                matches!(
                    k,
                    EventKind::EdgeLost {
                        cause: LinkLoss::Occlusion,
                        ..
                    }
                )
            }),
            edge_gains: count(&|k| matches!(k, EventKind::EdgeGained { .. })),
            team_changes: events
                .iter()
                .filter(|e| {
                    matches!(
                        e.kind,
                        EventKind::AgentDied { .. }
                            | EventKind::AgentRejoined { .. }
                            | EventKind::CommandsStalled { .. }
                            | EventKind::CommandsResumed { .. }
                    )
                })
                .map(|e| e.time)
                .collect(),
        }
    }
}

impl Summary {
    /// The summary of a run of `scenario` from its accumulated figures and counts.
    pub fn new(
        scenario: &scenario::Scenario,
        exit: &ExitReason,
        figures: AccumulatedFigures,
        counts: RunCounts,
        duration_s: f64,
        wall_s: f64,
        messages: Option<MessageStats>,
    ) -> Self {
        Self::assemble(
            scenario,
            exit.end(),
            exit.describe(),
            *exit == ExitReason::Completed,
            figures,
            counts,
            duration_s,
            wall_s,
            messages,
        )
    }

    /// As [`Summary::new`], with the exit given as its description (read back from a
    /// run directory).
    #[allow(clippy::too_many_arguments)]
    pub fn assemble(
        scenario: &scenario::Scenario,
        exit: crate::RunEnd,
        exit_reason: String,
        completed: bool,
        f: AccumulatedFigures,
        c: RunCounts,
        duration_s: f64,
        wall_s: f64,
        messages: Option<MessageStats>,
    ) -> Self {
        let operated: Vec<usize> = scenario.operators.iter().map(|o| o.agent).collect();
        // The warm-up holds every robot: speeds are over the rest of the run.
        let moving_s = (duration_s - scenario.controller.warmup).max(1e-9);
        let mut summary = Self {
            scenario: scenario.name.clone(),
            seed: scenario.seed,
            estimator: scenario.estimator.mode.as_str().to_owned(),
            completed,
            exit_reason,
            exit,
            lambda_min: scenario.potential.lambda_min,
            lambda7_min: f.lambda7_min,
            lambda7_below_min_fraction: f.lambda7_below_min_fraction,
            lambda_gap_min: f.lambda_gap_min,
            lambda_gap_small_fraction: f.lambda_gap_small_fraction,
            oscillation_median: f.motion.oscillation_median,
            oscillation_max: f.motion.oscillation_max,
            centroid_displacement: f.motion.centroid_displacement,
            follow_ratio: f.motion.follow_ratio(&operated),
            team_speed: f.motion.centroid_displacement / moving_s,
            operated_speed: f.motion.operated_displacement(&operated) / moving_s,
            e_lambda_mean: f.e_lambda_mean,
            e_lambda_p95: f.e_lambda_p95,
            e_lambda_rel_mean: f.e_lambda_rel_mean,
            e_lambda_rel_p95: f.e_lambda_rel_p95,
            e_lambda8_rel_mean: f.e_lambda8_rel_mean,
            e_lambda8_rel_p95: f.e_lambda8_rel_p95,
            certificate_coverage: f.certificate_coverage,
            certificate_ratio_median: f.certificate_ratio_median,
            e_lambda_converged_s: f.e_lambda_converged_s,
            position_error_mean: f.position_error_mean,
            position_error_max: f.position_error_max,
            tracking_error_mean: f.tracking_error_mean,
            tracking_error_max: f.tracking_error_max,
            min_pair_distance: c.min_pair_distance,
            collisions: c.collisions,
            edges_min: c.edges_min,
            edges_max: c.edges_max,
            edge_losses: c.edge_losses,
            edge_losses_range: c.edge_losses_range,
            edge_losses_occlusion: c.edge_losses_occlusion,
            edge_gains: c.edge_gains,
            duration_s,
            wall_s,
            realtime_factor: if wall_s.is_nan() {
                f64::NAN
            } else {
                duration_s / wall_s.max(1e-9)
            },
            recoveries: recoveries(&f.below_min, &c.team_changes, f.ends_below_min),
            recovery_longest_s: 0.0,
            failures: Vec::new(),
            state_message_bytes: scenario.state_message_bytes() as u64,
            comms_bytes_per_robot_per_s: scenario
                .channel()
                .bytes_per_s(scenario.state_message_bytes()),
            comms: scenario.comms,
            messages,
        };
        summary.recovery_longest_s = summary
            .recoveries
            .iter()
            .map(|r| r.length_s)
            .fold(0.0, f64::max);
        summary.failures = summary.failures_of();
        summary
    }
}

#[cfg(test)]
mod tests;
