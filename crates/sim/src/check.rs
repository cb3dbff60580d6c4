//! What `swarm check` says about a scenario, as labelled lines: the CLI prints them, the
//! Python package returns them.

use scenario::{Scenario, StartReport};

/// What `swarm check` prints after its first line, as (label, text) pairs in order: the
/// label is the line's first column ("scenario", "gains", "warning", ...).
pub fn check_lines(scenario: &Scenario, report: &StartReport) -> Vec<(&'static str, String)> {
    let mut lines: Vec<(&'static str, String)> = vec![
        ("scenario", scenario.name.clone()),
        (
            "agents",
            format!(
                "{} (special {}, operators {:?})",
                scenario.n(),
                scenario.agents.special,
                scenario
                    .operators
                    .iter()
                    .map(|o| o.agent)
                    .collect::<Vec<_>>()
            ),
        ),
        ("estimator", scenario.estimator.mode.as_str().to_owned()),
    ];
    lines.extend(gains_lines(scenario, report));
    let potential = &scenario.potential;
    let c = &scenario.controller;
    match c.law {
        scenario::ControlLaw::Barrier => {
            let critical =
                scenario::critical_loop_rate(&scenario.quadrotor, scenario.rates.agent_hz);
            lines.push((
                "controller",
                format!(
                    "barrier: holds the estimate above lambda_b = {} (lambda_min {} + margin {}, which the estimate's error must stay inside), recovers to lambda_safe {}; barrier_rate {} and recovery_rate {} 1/s against a limit of {:.2} (the loop oscillates above {critical:.2} 1/s)",
                    potential.lambda_min + c.barrier_margin,
                    potential.lambda_min,
                    c.barrier_margin,
                    potential.lambda_safe,
                    c.barrier_rate,
                    c.recovery_rate,
                    critical / scenario::LOOP_GAIN_MARGIN,
                ),
            ));
        }
        // The potential V shapes only the gradient law's command.
        scenario::ControlLaw::Gradient => {
            lines.push((
                "potential",
                match potential.margin() {
                    Some(margin) => format!(
                        "safe: no force above lambda_safe {}; margin {margin:.3} over lambda_min {} (the estimate's error must stay inside it)",
                        potential.lambda_safe, potential.lambda_min
                    ),
                    None => format!(
                        "inverse: k/(lambda - lambda_min), lambda_min {}",
                        potential.lambda_min
                    ),
                },
            ));
            lines.push((
                "controller",
                "gradient: the paper's eq. 34 with the potential above".to_owned(),
            ));
        }
    }
    lines.extend(levels_line(scenario));
    lines.push(("warm-up", warmup_line(scenario, report)));
    lines.push(("comms", comms_line(scenario)));
    if !scenario.faults.is_empty() {
        let script: Vec<String> = scenario
            .faults
            .iter()
            .map(|f| format!("{} at {} s", f.describe(), f.at()))
            .collect();
        lines.push(("faults", script.join("; ")));
    }
    for warning in scenario.warnings() {
        lines.push(("warning", warning));
    }
    lines.push((
        "wall time",
        format!(
            "~{:.0} s in one process (swarm sim) for {} s simulated: ~5 ms per simulated second for six robots at 1 kHz, growing as n^1.5 and with the agent rate (docs/results/2026-12-14-benchmarks.md); lockstep processes take ~25x that",
            expected_wall_s(scenario),
            scenario.duration
        ),
    ));
    lines.push(("start lambda7", format!("{:.6}", report.lambda7)));
    lines.push(("start lambda8", format!("{:.6}", report.lambda8)));
    lines.push(("start edges", report.edges.to_string()));
    lines.push((
        "mu(T'T)",
        format!("{:.4} .. {:.4}", report.gram_min, report.gram_max),
    ));
    lines
}

/// How long the robots hold still at the start, and when the certificate is expected to
/// end that: from a start error of about λ̂7 itself to a certificate (2–4× the error)
/// within the tolerance, at half the derived rate `k2 (λ8 − λ7)` (the consensus in the
/// loop costs 20–80 % of it: docs/design/estimation.md).
fn warmup_line(scenario: &Scenario, report: &StartReport) -> String {
    let c = &scenario.controller;
    let cap = c.warmup_end_cap();
    if c.warmup_tolerance == 0.0 || cap <= c.warmup {
        return format!("commands held at zero for {} s", c.warmup);
    }
    let g = &scenario.estimator.projected;
    let rate = 0.5 * g.k2 * (report.lambda8 - report.lambda7);
    let expected = if scenario.estimator.mode == scenario::EstimatorMode::Paper
        || !(rate.is_finite() && rate > 0.0)
    {
        String::new()
    } else {
        let t = (3.0 / c.warmup_tolerance).ln().max(0.0) / rate;
        format!(
            "; expected after ~{:.1} s (the error from ~100 % to a third of the tolerance at half of k2 (lambda8 - lambda7) = {rate:.2} 1/s){}",
            t.clamp(c.warmup, cap),
            if t > cap { ", so the cap ends it" } else { "" }
        )
    };
    format!(
        "commands held at zero for at least {} s, then until each robot's certificate bounds its lambda7_hat error within {} % of lambda7_hat, at most {cap} s{expected}",
        c.warmup,
        100.0 * c.warmup_tolerance,
    )
}

/// The radio: what each robot sends, how often, and what the channel does to it.
fn comms_line(scenario: &Scenario) -> String {
    let bytes = scenario.state_message_bytes();
    let c = scenario.channel();
    let kbit_s = 8.0 * c.bytes_per_s(bytes) / 1000.0;
    if c.is_ideal() {
        return format!(
            "ideal: each robot's state ({bytes} B) reaches every sensed neighbour at the next agent step, {kbit_s:.0} kbit/s per robot; a team mate unheard of after {:.3} s",
            scenario.member_timeout_s(),
        );
    }
    let range = c.range.map_or(String::new(), |r| {
        format!(", within {r} m of measured range")
    });
    format!(
        "a state ({bytes} B) every {} agent steps ({:.4} s, {kbit_s:.0} kbit/s per robot), {} % lost in bursts of {} on each directed link, {} s delay + up to {} s jitter{range}; a neighbour's state ages out after {:.3} s, a team mate unheard of after {:.3} s",
        c.period_steps,
        c.period_s(),
        100.0 * c.loss,
        c.burst,
        c.delay,
        c.jitter,
        scenario.state_max_age_s(),
        scenario.member_timeout_s(),
    )
}

/// A rough wall time of the in-process run, from the benchmarks' scaling (six robots
/// at 1 kHz: 5.1 ms per simulated second; 12, 24, 48 robots within 15 % of n^1.5).
fn expected_wall_s(scenario: &Scenario) -> f64 {
    let n = scenario.n() as f64;
    scenario.duration * 0.0051 * (n / 6.0).powf(1.5) * scenario.rates.agent_hz / 1000.0
}

/// The barrier levels and what `"auto"` gives for them, from the start's λ7.
fn levels_line(scenario: &Scenario) -> Option<(&'static str, String)> {
    if scenario.controller.law != scenario::ControlLaw::Barrier {
        return None;
    }
    let lambda7 = scenario::levels::start_lambda7(scenario)?;
    let lambda_min = scenario.potential.lambda_min;
    let (margin, safe) = scenario::levels::rule(lambda7, lambda_min);
    let mark = |value: f64, auto: f64| {
        if (value - auto).abs() <= 1e-9 * auto.abs().max(1.0) {
            "auto".to_owned()
        } else {
            format!("given; auto {auto:.4}")
        }
    };
    let c = &scenario.controller;
    Some((
        "levels",
        format!(
            "barrier_margin {:.4} ({}), lambda_safe {:.4} ({}): auto takes a third of the room between the start's lambda7 {lambda7:.4} (no obstacles) and lambda_min {lambda_min} as the margin, two thirds as lambda_safe; safety filter {} (filter_rate {} 1/s, pairs and obstacles kept {:.2} m / {} m apart at clearance_rate {} 1/s)",
            c.barrier_margin,
            mark(c.barrier_margin, margin),
            scenario.potential.lambda_safe,
            mark(scenario.potential.lambda_safe, safe),
            if c.safety_filter { "on" } else { "off" },
            c.filter_rate,
            if c.clearance_stop > 0.0 {
                c.clearance_stop
            } else {
                0.5 * (scenario.weights.min_clearance + scenario.weights.safe_clearance)
            },
            scenario.weights.min_clearance,
            c.clearance_rate,
        ),
    ))
}

/// The gains in use, which of them `"auto"` derived, and the time-scale separation they
/// keep (with the start figures of `report`, obstacles included).
fn gains_lines(scenario: &Scenario, report: &StartReport) -> Vec<(&'static str, String)> {
    let (c, e) = (&scenario.consensus, &scenario.estimator);
    let g = e.gains();
    let paper = e.mode == scenario::EstimatorMode::Paper;
    let derived = scenario::gains::derive(scenario);
    let round = |x: f64| (x * 1e4).round() / 1e4;
    let show = |key: &str, value: f64| {
        let mark = match derived.and_then(|d| d.value(key)) {
            // The power iteration's momentum follows a given k2.
            Some(d)
                if (d - value).abs() > 1e-9 * d.abs() && key == "estimator.projected.momentum" =>
            {
                format!(" (for the k2 in use; auto {})", round(d))
            }
            // A given position momentum divides the derived position gains by 1 - β.
            Some(d)
                if (d - value).abs() > 1e-9 * d.abs()
                    && key.starts_with("estimator.")
                    && key.ends_with("_gain")
                    && e.position_momentum != 0.0 =>
            {
                format!(" (for the position_momentum in use; auto {})", round(d))
            }
            Some(d) if (d - value).abs() > 1e-9 * d.abs() => format!(" (given; auto {})", round(d)),
            _ => String::new(),
        };
        format!(
            "{} {}{mark}",
            key.rsplit('.').next().unwrap_or(key),
            round(value)
        )
    };
    let dt = 1.0 / scenario.rates.agent_hz;
    let mut lines = vec![(
        "gains",
        format!(
            "{}: consensus {}, {}, {}; {} {}, {}, {}, {}; {}, {}, {}, position_scaling {}",
            match e.gains {
                _ if paper => "explicit (the paper's form: auto derives nothing)",
                scenario::GainsMode::Auto => "auto (a given value that differs says so)",
                scenario::GainsMode::Explicit => "explicit",
            },
            show("consensus.gamma", c.gamma),
            show("consensus.k_p", c.k_p),
            show("consensus.k_i", c.k_i),
            e.mode.as_str(),
            show("estimator.projected.k1", g.k1),
            show("estimator.projected.k2", g.k2),
            show("estimator.projected.k3", g.k3),
            show("estimator.projected.momentum", g.momentum),
            show("estimator.position_gain", e.position_gain),
            show("estimator.anchor_gain", e.anchor_gain),
            show("estimator.position_momentum", e.position_momentum),
            e.position_scaling.as_str(),
        ),
    )];
    if let Some(d) = derived {
        lines.push((
        "gains from",
        format!("n = {}, dt = {} s{}, start without obstacles: lambda7 {:.3}, lambda_max {:.3}; k2 set by {}",
            d.n,
            d.dt,
            if d.coupling_step > d.dt {
                format!(" (the power iteration's coupling h = {:.4} s through the radio)", d.coupling_step)
            } else {
                String::new()
            },
            d.lambda7,
            d.lambda_max,
            d.k2_rule()
        ),
        ));
    }
    lines.push((
        "time scales",
        format!("consensus step (gamma + k_p n) dt = {:.2} (< 2), integral (k_i n dt)^2 / ((gamma + k_p n) dt) = {:.2} (< 1); k1 / gamma = {:.2} (projection against the consensus it reads); power step (1 - momentum) k2 lambda_max dt = {:.2} (< 1.5){}; k1 / (k2 lambda7) = {:.2}, k3 / (k2 lambda7) = {:.2} (> 1); position step (1 - position_momentum) (2 k_pos D^2 (n - 1) + k_anc) dt = {:.2} (< 2)",
        scenario.consensus_step(),
        scenario.consensus_integral_step(),
        g.k1 / c.gamma,
        (1.0 - g.momentum) * g.k2 * report.lambda_max * dt,
        {
            let channel = scenario.channel();
            if channel.states_are_late() {
                let h = channel.coupling_step_s();
                format!(", through the radio k2 lambda_max h = {:.2} (< 1.5, h = {h:.4} s)", g.k2 * report.lambda_max * h)
            } else {
                String::new()
            }
        },
        g.k1 / (g.k2 * report.lambda7),
        g.k3 / (g.k2 * report.lambda7),
        scenario.position_step(),
        ),
    ));
    if !paper && report.lambda8.is_finite() && report.lambda8 > report.lambda7 {
        let rate = g.k2 * (report.lambda8 - report.lambda7);
        lines.push((
        "convergence",
        format!("the eigenvector estimate's error decays at most at k2 (lambda8 - lambda7) = {rate:.2} 1/s at the start: {:.1} s per decade or more (the consensus in the loop slows it, to about half at 48 robots: docs/design/estimation.md)",
            std::f64::consts::LN_10 / rate
        ),
        ));
    }
    lines
}
