use rundir::metrics::{Accumulator, min_pair_distance};
use rundir::{RunCounts, Summary};

use crate::{ReportError, RunData};

/// The summary recomputed from the CSVs with the live recorder's formulas (the same
/// functions of `rundir`). Figures the live run takes at every tick (min pair distance,
/// edge count range) are recomputed at the log rate; wall time and message figures are
/// copied from `summary.json`.
pub fn recompute_summary(data: &RunData) -> Result<Summary, ReportError> {
    let s = &data.scenario;
    let mut accumulator =
        Accumulator::new(s.controller.warmup, s.potential.lambda_min, s.rates.log_hz);
    let mut min_pair = f64::INFINITY;
    for (owned, figures) in data.instants()? {
        accumulator.push(
            &owned.input(s.agents.special, s.potential.lambda_min),
            &figures,
        );
        min_pair = min_pair.min(min_pair_distance(&owned.positions));
    }
    let edges = data.rigidity.col("edges")?;
    let edges_range = (
        edges.iter().copied().fold(f64::INFINITY, f64::min) as u64,
        edges.iter().copied().fold(0.0, f64::max) as u64,
    );
    let counts = RunCounts::from_events(&data.events, min_pair, edges_range);
    let live = data.live_summary.as_ref();
    let t = data.rigidity.time();
    let log_dt = 1.0 / s.rates.log_hz;
    let duration_s = live.map_or(t.last().copied().unwrap_or(0.0) + log_dt, |l| l.duration_s);
    Ok(Summary::assemble(
        s,
        live.map_or(rundir::RunEnd::Unknown, |l| l.exit),
        live.map_or_else(
            || {
                format!(
                    "ended without a summary (killed?) after t = {:.3} s",
                    t.last().copied().unwrap_or(0.0)
                )
            },
            |l| l.exit_reason.clone(),
        ),
        live.is_some_and(|l| l.completed),
        accumulator.finish(),
        counts,
        duration_s,
        live.map_or(f64::NAN, |l| l.wall_s),
        live.and_then(|l| l.messages.clone()),
    ))
}
