use sim::{Summary, percentile};

use crate::RunData;

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn norm(x: f64, y: f64, z: f64) -> f64 {
    (x * x + y * y + z * z).sqrt()
}

/// The summary recomputed from the CSVs with the live recorder's formulas. Figures the
/// live run takes at every tick (min pair distance, edge count range) are recomputed at
/// the log rate; wall time and message figures are copied from `summary.json`.
pub fn recompute_summary(data: &RunData) -> Summary {
    let s = &data.scenario;
    let n = data.n();
    let t = data.rigidity.time();
    let col = |table: &crate::Table, name: &str| table.col(name).expect("checked at load").to_vec();
    let lambda7 = col(&data.rigidity, "lambda7");
    let lambda8 = col(&data.rigidity, "lambda8");
    let hats: Vec<Vec<f64>> = (0..n)
        .map(|i| col(&data.rigidity, &format!("lambda7_hat_{i}")))
        .collect();
    let coords =
        |table: &crate::Table, prefix: &str, i: usize, names: [&str; 3]| -> [Vec<f64>; 3] {
            names.map(|q| col(table, &format!("{prefix}{i}_{q}")))
        };
    let real: Vec<[Vec<f64>; 3]> = (0..n)
        .map(|i| coords(&data.truth, "robot", i, ["x_m", "y_m", "z_m"]))
        .collect();
    let reference: Vec<[Vec<f64>; 3]> = (0..n)
        .map(|i| coords(&data.truth, "robot", i, ["ref_x_m", "ref_y_m", "ref_z_m"]))
        .collect();
    let estimate: Vec<[Vec<f64>; 3]> = (0..n)
        .map(|i| {
            coords(
                &data.agents,
                "agent",
                i,
                ["px_hat_m", "py_hat_m", "pz_hat_m"],
            )
        })
        .collect();
    let deaths = data.deaths();

    let (mut e_lambda, mut e_rel, mut position, mut tracking) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut position_max, mut tracking_max) = (f64::NAN, f64::NAN);
    let mut min_pair = f64::INFINITY;
    for k in 0..t.len() {
        let live: Vec<usize> = (0..n)
            .filter(|&i| !deaths.iter().any(|&(a, td)| a == i && td <= t[k]))
            .collect();
        let track = mean(
            &(0..n)
                .map(|i| {
                    norm(
                        reference[i][0][k] - real[i][0][k],
                        reference[i][1][k] - real[i][1][k],
                        reference[i][2][k] - real[i][2][k],
                    )
                })
                .collect::<Vec<_>>(),
        );
        tracking.push(track);
        tracking_max = tracking_max.max(track);
        for u in 0..n {
            for v in u + 1..n {
                min_pair = min_pair.min(norm(
                    real[u][0][k] - real[v][0][k],
                    real[u][1][k] - real[v][1][k],
                    real[u][2][k] - real[v][2][k],
                ));
            }
        }
        if t[k] < s.controller.warmup {
            continue;
        }
        let e = mean(
            &live
                .iter()
                .map(|&i| (lambda7[k] - hats[i][k]).abs())
                .collect::<Vec<_>>(),
        );
        e_lambda.push(e);
        e_rel.push(e / lambda7[k]);
        let origin = if live.contains(&s.agents.special) {
            s.agents.special
        } else {
            live[0]
        };
        let errors: Vec<f64> = live
            .iter()
            .filter(|&&i| i != origin)
            .map(|&i| {
                let d = |a: usize| {
                    (estimate[i][a][k] - estimate[origin][a][k])
                        - (real[i][a][k] - real[origin][a][k])
                };
                norm(d(0), d(1), d(2))
            })
            .collect();
        position.push(mean(&errors));
        position_max = position_max.max(errors.iter().copied().fold(f64::NAN, f64::max));
    }
    let count = |kind: &str| data.events.iter().filter(|(_, e, _)| e == kind).count() as u64;
    let edges = col(&data.rigidity, "edges");
    let live = data.live_summary.as_ref();
    let log_dt = 1.0 / s.rates.log_hz;
    let duration_s = live.map_or(t.last().copied().unwrap_or(0.0) + log_dt, |l| l.duration_s);
    let wall_s = live.map_or(f64::NAN, |l| l.wall_s);
    Summary {
        scenario: s.name.clone(),
        seed: s.seed,
        estimator: s.estimator.mode.as_str().to_owned(),
        completed: live.is_some_and(|l| l.completed),
        exit_reason: live.map_or_else(
            || "unknown (no summary.json)".to_owned(),
            |l| l.exit_reason.clone(),
        ),
        lambda_min: s.potential.lambda_min,
        lambda7_min: lambda7.iter().copied().fold(f64::INFINITY, f64::min),
        lambda7_below_min_fraction: lambda7
            .iter()
            .filter(|&&l| l <= s.potential.lambda_min)
            .count() as f64
            / lambda7.len().max(1) as f64,
        lambda_gap_min: lambda7
            .iter()
            .zip(&lambda8)
            .map(|(a, b)| b - a)
            .fold(f64::INFINITY, f64::min),
        e_lambda_mean: mean(&e_lambda),
        e_lambda_p95: percentile(&e_lambda, 0.95),
        e_lambda_rel_mean: mean(&e_rel),
        e_lambda_rel_p95: percentile(&e_rel, 0.95),
        position_error_mean: mean(&position),
        position_error_max: position_max,
        tracking_error_mean: mean(&tracking),
        tracking_error_max: tracking_max,
        min_pair_distance: min_pair,
        collisions: count("collision"),
        edges_min: edges.iter().copied().fold(f64::INFINITY, f64::min) as u64,
        edges_max: edges.iter().copied().fold(0.0, f64::max) as u64,
        edge_losses: count("edge lost"),
        edge_gains: count("edge gained"),
        duration_s,
        wall_s,
        realtime_factor: duration_s / wall_s,
        messages: live.and_then(|l| l.messages.clone()),
    }
}
