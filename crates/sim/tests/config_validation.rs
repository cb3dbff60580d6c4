//! Every invalid-config case is refused with a message naming the key and the value.

use std::path::PathBuf;

fn default_config() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    ))
}

#[track_caller]
fn refused(overrides: &[&str], needles: &[&str]) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let error = sim::load_checked(&default_config(), &overrides)
        .expect_err("must be refused")
        .to_string();
    for needle in needles {
        assert!(
            error.contains(needle),
            "{overrides:?}: expected {needle:?} in {error:?}"
        );
    }
}

#[test]
fn the_default_scenario_is_valid() {
    let (scenario, report) = sim::load_checked(&default_config(), &[]).unwrap();
    assert_eq!(scenario.n(), 6);
    assert!(report.lambda7 > scenario.potential.lambda_min);
    assert!(report.edges >= 12);
}

#[test]
fn unknown_keys_name_their_path() {
    refused(&["estimator.k4=1"], &["estimator.k4", "unknown field `k4`"]);
    refused(&["world.pillars=[]"], &["world.pillars", "unknown field"]);
    refused(
        &["estimator.mode=paperr"],
        &["estimator.mode", "unknown variant `paperr`"],
    );
    refused(&["operators.0.speed=0.3"], &["operators[0].speed"]);
}

#[test]
fn non_finite_numbers_are_refused() {
    refused(
        &["weights.sensing_range=nan"],
        &["weights.sensing_range = NaN", "finite"],
    );
    refused(
        &["agents.positions.2=[0.0, inf, 1.0]"],
        &["agents.positions[2][1] = inf"],
    );
    refused(&["duration=-inf"], &["duration = -inf"]);
}

#[test]
fn negative_and_inconsistent_values_are_refused() {
    refused(
        &["sensing.range_noise=-0.1"],
        &["sensing.range_noise = -0.1", ">= 0"],
    );
    refused(&["duration=0"], &["duration = 0"]);
    refused(
        &["weights.min_clearance=1.7"],
        &["weights.min_clearance = 1.7", "l_min < l_safe"],
    );
    refused(
        &[
            "weights.los_min_clearance=0.9",
            "weights.los_safe_clearance=0.8",
        ],
        &["weights.los_min_clearance = 0.9", "los_safe_clearance"],
    );
    refused(
        &["weights.los_safe_clearance=6.5"],
        &["weights.los_safe_clearance = 6.5", "sensing_range"],
    );
    refused(
        &[r#"faults=[{kind="stall", agent=6, at=1.0, duration=1.0}]"#],
        &["faults[0].agent = 6", "6 agents"],
    );
    refused(
        &[r#"faults=[{kind="kill", agent=1, at=500.0}]"#],
        &["faults[0].at = 500", "duration"],
    );
    refused(
        &[r#"faults=[{kind="drop_link", link=[2, 2], at=1.0, duration=1.0}]"#],
        &["faults[0].link", "two different agents"],
    );
    refused(
        &[r#"faults=[{kind="stall", agent=1, at=1.0, duration=0.0}]"#],
        &["faults[0].duration = 0"],
    );
    refused(
        &[r#"faults=[{kind="explode", agent=1, at=1.0}]"#],
        &["faults[0].kind", "unknown variant"],
    );
    refused(&["sensing.dropout=1.0"], &["sensing.dropout = 1", "[0, 1)"]);
    refused(
        &["sensing.outliers.rate=-0.1"],
        &["sensing.outliers.rate = -0.1", "[0, 1)"],
    );
    refused(
        &["sensing.outliers.size=7"],
        &["sensing.outliers.size = 7", "sensing_range"],
    );
    refused(&["sensing.latency=2"], &["sensing.latency = 2", "[0, 1]"]);
    refused(
        &["estimator.range_gate=-1"],
        &["estimator.range_gate = -1", ">= 0"],
    );
    refused(
        &["estimator.link_hold=0"],
        &["estimator.link_hold = 0", "range_gate is on"],
    );
    refused(
        &["weights.sensing_fade_start=6.5"],
        &["weights.sensing_fade_start = 6.5", "D_fade < D"],
    );
    refused(&["potential.lambda_min=0"], &["potential.lambda_min = 0"]);
    refused(&["potential.lambda_min=-2"], &["potential.lambda_min = -2"]);
    refused(
        &["world.cylinders.0.radius=-1"],
        &["world.cylinders[0].radius = -1"],
    );
    refused(&["agents.special=9"], &["agents.special = 9"]);
    refused(&["operators.0.agent=7"], &["operators[0].agent = 7"]);
    refused(
        &["operators.1.agent=0"],
        &["operators[1].agent = 0", "already has an operator"],
    );
    refused(
        &["operators.0.max_speed=1.5"],
        &["operators[0].max_speed = 1.5", "controller.max_speed"],
    );
    refused(
        &["rates.physics_hz=1500"],
        &["rates.physics_hz = 1500", "whole multiple"],
    );
    refused(&["quadrotor.max_thrust=9"], &["quadrotor.max_thrust = 9"]);
    refused(
        &["agents.positions.1=[-2.4, 0.46, 0.1]"],
        &["agents.positions[1]", "floor"],
    );
    refused(
        &["consensus.k_p=400"],
        &["consensus.k_p = 400", "stable explicit step"],
    );
}

#[test]
fn a_start_that_is_not_rigid_or_too_weak_is_refused() {
    // Planar start: never infinitesimally rigid in 3-D.
    refused(
        &[
            "agents.positions=[[0.0,0.0,3.0],[4.0,0.0,3.0],[0.0,4.0,3.0],[4.0,4.0,3.0],[2.0,2.0,3.0],[-2.0,2.0,3.0]]",
            // Clear of the pillars (one stands 0.3 m from [4, 4]).
            "world.cylinders=[]",
        ],
        &["agents.positions", "not infinitesimally rigid"],
    );
    // Rigid, but λ7 below λmin (Assumption III.4).
    refused(
        &["potential.lambda_min=20", "potential.lambda_safe=30"],
        &["agents.positions", "must exceed potential.lambda_min = 20"],
    );
}

#[test]
fn a_special_agent_without_two_non_collinear_neighbours_is_refused() {
    // Agent 0 moved away: within range of agent 2 only.
    refused(
        &["agents.positions.0=[-1.2, 8.0, 4.87]"],
        &["agents.special = 0", "needs two non-collinear"],
    );
}

#[test]
fn gains_that_break_the_convergence_conditions_are_refused() {
    refused(
        &["estimator.projected.k1=50"],
        &["estimator.projected.k1 = 50", "must exceed k2*lambda7"],
    );
    refused(
        &["estimator.projected.k3=80"],
        &["estimator.projected.k3 = 80", "must exceed k2*lambda7"],
    );
    refused(
        &["estimator.mode=paper", "estimator.paper.k1=3"],
        &["estimator.paper.k1 = 3", "mu_min", "k1*mu_min/k2"],
    );
    // The explicit step: the paper's TTᵀ is stiff (k1·μmax), it needs a shorter step.
    refused(
        &["estimator.mode=paper"],
        &["rates.agent_hz = 1000", "paper estimator", "< 1.5"],
    );
    // With the step it needs, the same config is accepted.
    let ok: Vec<String> = [
        "estimator.mode=paper",
        "rates.agent_hz=5000",
        "rates.physics_hz=5000",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sim::load_checked(&default_config(), &ok).expect("paper mode with its step");
}

#[test]
fn a_momentum_outside_its_range_is_refused_and_a_partial_gain_table_is_taken() {
    refused(
        &["estimator.projected.momentum=0.99"],
        &["estimator.projected.momentum = 0.99", "[0, 0.99)"],
    );
    refused(
        &["estimator.projected.momentum=-0.1"],
        &["estimator.projected.momentum = -0.1"],
    );
    refused(
        &["estimator.projected.k4=1"],
        &["estimator.projected.k4", "unknown field"],
    );
    // One gain set alone keeps the others (the file gives the derived ones); the momentum
    // follows the given k2.
    let (scenario, _) =
        sim::load_checked(&default_config(), &["estimator.projected.k2=3".to_string()])
            .expect("a table that gives k2 alone");
    let derived = scenario::gains::derive(&scenario).expect("derived gains");
    let g = scenario.estimator.projected;
    assert_eq!(g.k2, 3.0);
    assert!(
        (g.k1 - derived.k1).abs() < 1e-9 * derived.k1
            && (g.k3 - derived.k3).abs() < 1e-9 * derived.k3
    );
    assert_eq!(g.momentum, 0.0, "k2 = 3 fits the plain step");
}

#[test]
fn malformed_overrides_are_refused() {
    refused(&["duration"], &["--set duration", "KEY=VALUE"]);
    refused(
        &["operators.5.max_speed=0.1"],
        &["operators.5", "out of range"],
    );
    refused(&["agents..special=1"], &["empty key segment"]);
}

#[test]
fn a_safe_potential_needs_its_safe_level_above_lambda_min() {
    refused(
        &["potential.shape=safe", "potential.lambda_safe=4.0"],
        &["potential.lambda_safe = 4", "must exceed lambda_min"],
    );
    refused(
        &["potential.shape=safest"],
        &["potential.shape", "unknown variant `safest`"],
    );
    let ok = ["potential.shape=safe", "potential.lambda_safe=10.0"].map(str::to_owned);
    let (scenario, _) = sim::load_checked(&default_config(), &ok).expect("a valid safe level");
    assert_eq!(
        scenario.potential.margin(),
        Some(10.0 - scenario.potential.lambda_min)
    );
}

#[test]
fn a_start_inside_or_next_to_an_obstacle_names_the_obstacle() {
    // Named as a collision with the obstacle, not as "not infinitesimally rigid".
    refused(
        &["world.cylinders=[{center=[2.5,-1.0],radius=0.3,z_min=0.0,z_max=8.0}]"],
        &[
            "agents.positions[0] = [2.84, -1.36, 5.26]",
            "is 0.195 m from world.cylinders[0]",
            "weights.min_clearance",
        ],
    );
    refused(
        &["agents.positions.1=[-2.4,0.46,0.9]"],
        &["agents.positions[1]", "from world.floor"],
    );
}

#[test]
fn rates_beyond_the_cap_are_refused() {
    // 1e12 Hz would hold the run in one tick, deaf to Ctrl-C.
    refused(
        &[
            "rates.physics_hz=1e12",
            "rates.agent_hz=1e12",
            "rates.log_hz=50",
        ],
        &["rates.physics_hz = 1000000000000", "at most 100000 Hz"],
    );
}

#[test]
fn barrier_law_gains_that_break_its_conditions_are_refused() {
    // λb = λmin + margin = 7.5 + 2: the recovery level must lie above it.
    refused(
        &["potential.lambda_safe=9.0", "controller.barrier_margin=2.0"],
        &[
            "potential.lambda_safe = 9",
            "lambda_min + controller.barrier_margin = 9.5",
        ],
    );
    // The derived levels are refused by name too when the rest contradicts them.
    refused(
        &["controller.barrier_margin=3.5"],
        &[
            "potential.lambda_safe = 10.04",
            "lambda_min + controller.barrier_margin = 11",
        ],
    );
    refused(
        &["controller.barrier_margin=\"derived\""],
        &[
            "controller.barrier_margin = \"derived\"",
            "a number or \"auto\"",
        ],
    );
    // The safety filter must leave the law its own rate, and obey the loop bound.
    refused(
        &["controller.filter_rate=0.5"],
        &[
            "controller.filter_rate = 0.5",
            ">= controller.barrier_rate = 1",
        ],
    );
    refused(
        &["controller.filter_rate=5.0"],
        &["controller.filter_rate = 5", "must be <= 3."],
    );
    refused(
        &["controller.clearance_stop=0.4"],
        &["controller.clearance_stop = 0.4", "two robot radii = 0.5 m"],
    );
    // A soft minimum over more than λ7 and λ8 needs eigenvectors the agents do not
    // estimate: the oracle only.
    refused(
        &["controller.cluster_size=3"],
        &[
            "controller.cluster_size = 3",
            "must be 2 unless estimator.mode = \"oracle\"",
        ],
    );
    refused(
        &["controller.cluster_size=7", "estimator.mode=\"oracle\""],
        &["controller.cluster_size = 7", "must be in 2..=6"],
    );
    refused(
        &["controller.steering=\"crowd\""],
        &["controller.steering", "unknown variant `crowd`"],
    );
    // The default quadrotor's loop oscillates above ~14 1/s; a quarter of it is allowed.
    refused(
        &["controller.barrier_rate=5.0", "controller.filter_rate=5.0"],
        &[
            "controller.barrier_rate = 5",
            "must be <= 3.",
            "oscillate above 1",
        ],
    );
    refused(
        &["controller.recovery_rate=-0.1"],
        &["controller.recovery_rate = -0.1", "must be > 0"],
    );
    refused(
        &["controller.operator_share=0.0"],
        &["controller.operator_share = 0", "(0, 1]"],
    );
    refused(
        &["controller.law=pid"],
        &["controller.law", "unknown variant `pid`"],
    );
    // The paper's law has no barrier conditions: the same rate passes.
    let ok = ["controller.law=gradient", "controller.barrier_rate=5.0"].map(str::to_owned);
    sim::load_checked(&default_config(), &ok).expect("gradient law ignores the barrier keys");
}

#[test]
fn critical_loop_rate_matches_a_direct_frequency_sweep() {
    // Independent: the phase of L(jω) = e^{−jωT} P(jω)/(jω) evaluated with complex
    // arithmetic at the crossover found by bisection on the imaginary part of L.
    let q = scenario::Quadrotor::default();
    let agent_hz = 1000.0;
    let loop_at = |w: f64| {
        let (kp, kd, tau, delay) = (q.kp, q.kd, q.attitude_time_constant, 1.0 / agent_hz);
        let num = (kp, kd * w);
        let den = (kp - w * w, kd * w - tau * w * w * w);
        let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        let div = |a: (f64, f64), b: (f64, f64)| {
            let d = b.0 * b.0 + b.1 * b.1;
            ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
        };
        let p = div(num, den);
        let integrator_and_delay = div(((delay * w).cos(), -(delay * w).sin()), (0.0, w));
        mul(p, integrator_and_delay)
    };
    // Between 4 and 30 rad/s the loop's phase passes −180°: Im L changes sign there.
    let (mut lo, mut hi) = (4.0_f64, 30.0_f64);
    assert!(loop_at(lo).1 < 0.0 && loop_at(hi).1 > 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if loop_at(mid).1 < 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let l = loop_at(lo);
    assert!(l.0 < 0.0, "phase -180 deg, not 0");
    let expected = 1.0 / l.0.hypot(l.1);
    let computed = scenario::critical_loop_rate(&q, agent_hz);
    assert!(
        (computed - expected).abs() / expected < 0.01,
        "{computed} vs {expected}"
    );
}

/// The per-robot capacity of the broadcasts and the wire is checked with the config, not
/// found by the processes at run time: 65 robots are refused naming the key and the cap.
#[test]
fn a_team_beyond_the_wire_capacity_is_refused_with_the_config() {
    let positions: Vec<String> = (0..=messages::MAX_TEAM)
        .map(|k| {
            format!(
                "[{}.0, {}.0, {}.0]",
                4 * (k % 5),
                4 * ((k / 5) % 5),
                2 + 4 * (k / 25)
            )
        })
        .collect();
    let set = format!("agents.positions=[{}]", positions.join(","));
    refused(
        &[&set],
        &["agents.positions", "65 positions", "at most 64 agents"],
    );
}
