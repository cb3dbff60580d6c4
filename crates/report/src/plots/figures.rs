use super::*;

/// Fig. 7: ‖(p̂_i − p̂_c) − (p_i − p_c)‖ per agent with its mean (dashed); a larger
/// team gets the team's mean and max first, then a few agents.
pub(super) fn fig7_position_error(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let n = frame.n;
    let s = frame.scenario;
    let t = frame.t.clone();
    let special = frame.special;
    let instants = &frame.instants;
    let mut panels = Vec::new();
    let others: Vec<usize> = (0..n).filter(|&i| i != special).collect();
    let shown = shown_robots(&others, data);
    if shown.len() < others.len() {
        let per_instant = |pick: fn(&[f64]) -> f64| -> Vec<f64> {
            instants
                .iter()
                .map(|(_, f)| {
                    let errors: Vec<f64> = f.position_errors.iter().flatten().copied().collect();
                    if errors.is_empty() {
                        f64::NAN
                    } else {
                        pick(&errors)
                    }
                })
                .collect()
        };
        let mean = per_instant(|e| e.iter().sum::<f64>() / e.len() as f64);
        let max = per_instant(|e| e.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        panels.push(Panel::new(
            format!("all {} agents", others.len()),
            "time [s]",
            "position error [m]",
            vec![
                series("mean", &t, &mean, BLACK),
                series("max", &t, &max, RED),
            ],
        ));
    }
    for &i in &shown {
        let err: Vec<f64> = instants
            .iter()
            .map(|(_, f)| f.position_errors[i].unwrap_or(f64::NAN))
            .collect();
        let after: Vec<f64> = t
            .iter()
            .zip(&err)
            .filter(|(tt, e)| **tt >= s.controller.warmup && e.is_finite())
            .map(|(_, e)| *e)
            .collect();
        let m = if after.is_empty() {
            f64::NAN
        } else {
            after.iter().sum::<f64>() / after.len() as f64
        };
        let mut lines = vec![series(format!("agent {i}"), &t, &err, pick(i))];
        if m.is_finite() {
            lines.push(constant(format!("mean {m:.3} m"), &t, m, BLACK));
        }
        panels.push(Panel::new(
            format!("agent {i}"),
            "time [s]",
            "position error [m]",
            lines,
        ));
    }
    let (rows, cols) = grid(panels.len(), 3);
    let some = if shown.len() < others.len() {
        format!(
            " (the team, then {} of {} agents)",
            shown.len(),
            others.len()
        )
    } else {
        String::new()
    };
    Figure {
        title: format!(
            "Fig. 7 — relative position estimation error w.r.t. special agent {special}{some}"
        ),
        rows,
        cols,
        panels,
        legend: true,
        size: (1500, 80 + 240 * rows.max(3) as u32),
    }
    .save(dir, "fig7_position_error")?;
    Ok(())
}

/// Fig. 8: λ7, every λ̂7_i, λmin; and e_λ(t) (eq. 35).
pub(super) fn fig8_lambda7(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let n = frame.n;
    let s = frame.scenario;
    let t = frame.t.clone();
    let lambda7 = col(&data.rigidity, "lambda7")?;
    let mut lines: Vec<Series> = (0..n)
        .map(|i| {
            // A legend of dozens of agents hides the plot: one entry for them all.
            let label = match (n <= MAX_LEGEND_AGENTS, i) {
                (true, _) => format!("estimate, agent {i}"),
                (false, 0) => format!("estimates of all {n} agents"),
                (false, _) => String::new(),
            };
            col(&data.rigidity, &format!("lambda7_hat_{i}")).map(|h| series(label, &t, &h, pick(i)))
        })
        .collect::<Result<_, _>>()?;
    let mut truth_line = series("λ7 (true)", &t, &lambda7, BLUE);
    truth_line.width = 3;
    lines.insert(0, truth_line);
    lines.push(constant(
        format!("λmin = {}", s.potential.lambda_min),
        &t,
        s.potential.lambda_min,
        RED,
    ));
    let e_lambda = col(&data.rigidity, "e_lambda")?;
    let warm: Vec<f64> = t
        .iter()
        .copied()
        .filter(|&x| x >= s.controller.warmup)
        .collect();
    let e_warm: Vec<f64> = t
        .iter()
        .zip(&e_lambda)
        .filter(|(x, _)| **x >= s.controller.warmup)
        .map(|(_, e)| *e)
        .collect();
    // The estimates start anywhere (random v̂): fit the axis to the truth and λmin.
    let top = lambda7
        .iter()
        .copied()
        .fold(s.potential.lambda_min, f64::max);
    let mut eigen = Panel::new(
        "true λ7 (thick) and each agent's estimate",
        "time [s]",
        "eigenvalue [m²]",
        lines,
    );
    eigen.y_range = Some((0.0, 1.25 * top));
    Figure {
        title: "Fig. 8 — rigidity eigenvalue: true λ7 and every agent's estimate; estimation error"
            .to_owned(),
        rows: 2,
        cols: 1,
        panels: vec![
            eigen,
            Panel::new(
                "e_λ = mean_i |λ7 − λ̂7_i| (after warm-up)",
                "time [s]",
                "e_λ [m²]",
                vec![series("e_λ", &warm, &e_warm, BLUE)],
            ),
        ],
        legend: true,
        size: (1400, 1000),
    }
    .save(dir, "fig8_lambda7")?;
    Ok(())
}

/// Fig. 9: every pair's W_uv(t): small multiples, or a heat map for a larger team.
pub(super) fn fig9_weights(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let n = frame.n;
    let t = frame.t.clone();
    let sensed = data.weights.series(t.len());
    let all_pairs = rigidity::complete_graph(n);
    if all_pairs.len() <= MAX_WEIGHT_PANELS {
        let panels = all_pairs
            .iter()
            .map(|&[u, v]| {
                let w = sensed
                    .iter()
                    .find(|(pair, _)| *pair == (u, v))
                    .map_or_else(|| vec![0.0; t.len()], |(_, w)| w.clone());
                let mut panel = Panel::new(
                    format!("W {u}-{v}"),
                    "time [s]",
                    "weight",
                    vec![series("", &t, &w, pick(u * n + v))],
                );
                panel.y_range = Some((-0.02, 1.05));
                panel
            })
            .collect::<Vec<_>>();
        let (rows, cols) = grid(panels.len(), 5);
        Figure {
            title: "Fig. 9 — edge weights W_uv(t) (0: link lost)".to_owned(),
            rows,
            cols,
            panels,
            legend: false,
            size: (1800, 300 * rows as u32 + 60),
        }
        .save(dir, "fig9_weights")?;
    } else {
        let rows: Vec<(String, Vec<f64>)> = sensed
            .into_iter()
            .map(|((u, v), w)| (format!("{u}-{v}"), w))
            .collect();
        let count = rows.len();
        HeatMap::binned(
            format!(
                "Fig. 9 — edge weights W_uv(t) of the {} pairs ever in sensing range \
                 (white: 0, link lost; dark blue: 1)",
                count
            ),
            &t,
            rows,
        )
        .save(dir, "fig9_weights")?;
    }
    Ok(())
}

/// Fig. 10: edge count.
pub(super) fn fig10_edges(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let t = frame.t.clone();
    let edges = col(&data.rigidity, "edges")?;
    Figure {
        title: "Fig. 10 — number of edges (non-zero weights)".to_owned(),
        rows: 1,
        cols: 1,
        panels: vec![Panel::new(
            "edges",
            "time [s]",
            "edges",
            vec![series("edges", &t, &edges, BLUE)],
        )],
        legend: false,
        size: (1200, 500),
    }
    .save(dir, "fig10_edges")?;
    Ok(())
}

/// Fig. 11: reference point (solid) vs real quadrotor (dashed), x/y/z per robot.
pub(super) fn fig11_positions(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let n = frame.n;
    let t = frame.t.clone();
    let mut panels = Vec::new();
    let everyone: Vec<usize> = (0..n).collect();
    let shown = shown_robots(&everyone, data);
    for &i in &shown {
        let mut lines = Vec::new();
        for (a, color) in [("x", RED), ("y", RGBColor(20, 140, 40)), ("z", BLUE)] {
            lines.push(series(
                format!("{a} reference"),
                &t,
                &col(&data.truth, &format!("robot{i}_ref_{a}_m"))?,
                color,
            ));
            let mut real = series(
                format!("{a} real"),
                &t,
                &col(&data.truth, &format!("robot{i}_{a}_m"))?,
                color,
            );
            real.dashed = true;
            lines.push(real);
        }
        panels.push(Panel::new(
            format!("robot {i}"),
            "time [s]",
            "position [m]",
            lines,
        ));
    }
    let (rows, cols) = grid(panels.len(), 3);
    let some = if shown.len() < n {
        format!(
            " ({} of {n} robots: the operated, the special, then by id)",
            shown.len()
        )
    } else {
        String::new()
    };
    Figure {
        title: format!(
            "Fig. 11 — reference point p_i (solid) and real quadrotor p_i,real (dashed){some}"
        ),
        rows,
        cols,
        panels,
        legend: true,
        size: (1600, 90 + 270 * rows.max(3) as u32),
    }
    .save(dir, "fig11_positions")?;
    Ok(())
}

/// Fig. 12: tracking error, eq. 36.
pub(super) fn fig12_tracking_error(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let t = frame.t.clone();
    let instants = &frame.instants;
    let e_track: Vec<f64> = instants.iter().map(|(_, f)| f.tracking_error).collect();
    Figure {
        title: "Fig. 12 — tracking error e_track = mean_i ‖p_i − p_i,real‖ (eq. 36)".to_owned(),
        rows: 1,
        cols: 1,
        panels: vec![Panel::new(
            "tracking error",
            "time [s]",
            "e_track [m]",
            vec![series("e_track", &t, &e_track, BLUE)],
        )],
        legend: false,
        size: (1200, 500),
    }
    .save(dir, "fig12_tracking_error")?;
    Ok(())
}

/// Top view: obstacles and every robot's path (start: dot).
pub(super) fn trajectories_top(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let n = frame.n;
    let s = frame.scenario;
    let mut panel = Panel::new("top view", "x [m]", "y [m]", Vec::new());
    panel.equal_aspect = true;
    for i in 0..n {
        let (x, y) = (
            col(&data.truth, &format!("robot{i}_x_m"))?,
            col(&data.truth, &format!("robot{i}_y_m"))?,
        );
        let mut path = series(
            format!(
                "robot {i}{}",
                if s.is_operator(i) { " (operator)" } else { "" }
            ),
            &x,
            &y,
            pick(i),
        );
        path.width = 2;
        panel.lines.push(path);
    }
    let circle = |cx: f64, cy: f64, r: f64| {
        (0..32)
            .map(|k| {
                let a = k as f64 / 32.0 * std::f64::consts::TAU;
                (cx + r * a.cos(), cy + r * a.sin())
            })
            .collect::<Vec<_>>()
    };
    for c in &s.world.cylinders {
        panel
            .shapes
            .push(circle(c.center[0], c.center[1], c.radius));
    }
    for sp in &s.world.spheres {
        panel
            .shapes
            .push(circle(sp.center[0], sp.center[1], sp.radius));
    }
    for b in &s.world.boxes {
        let (cx, cy, hx, hy) = (
            b.center[0],
            b.center[1],
            b.half_extents[0],
            b.half_extents[1],
        );
        panel.shapes.push(vec![
            (cx - hx, cy - hy),
            (cx + hx, cy - hy),
            (cx + hx, cy + hy),
            (cx - hx, cy + hy),
        ]);
    }
    Figure {
        title: "Top view — robot paths and obstacles (grey)".to_owned(),
        rows: 1,
        cols: 1,
        panels: vec![panel],
        legend: true,
        size: (1600, 1000),
    }
    .save(dir, "trajectories_top")?;
    Ok(())
}

/// λ8 − λ7.
pub(super) fn lambda_gap(frame: &Frame, dir: &Path) -> Result<(), ReportError> {
    let data = frame.data;
    let t = frame.t.clone();
    let gap = col(&data.rigidity, "lambda_gap")?;
    Figure {
        title: "Gap between the rigidity eigenvalue and the next one, λ8 − λ7".to_owned(),
        rows: 1,
        cols: 1,
        panels: vec![Panel::new(
            "λ8 − λ7",
            "time [s]",
            "gap [m²]",
            vec![
                series("λ8 − λ7", &t, &gap, BLUE),
                constant("", &t, 0.0, GREY),
            ],
        )],
        legend: false,
        size: (1200, 500),
    }
    .save(dir, "lambda_gap")
}
