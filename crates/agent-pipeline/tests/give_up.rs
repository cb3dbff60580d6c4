//! A team that cannot restore rigidity holds position and says so
//! (`controller.recovery_timeout`).

mod common;

use agent_pipeline::{Agent, AgentState, Measurements};
use rigidity::Vec3;
use scenario::Scenario;

const TIMEOUT_S: f64 = 3.0;
const WARMUP_S: f64 = 1.0;

fn scenario(recovery_timeout: f64) -> Scenario {
    let text = format!(
        r#"
name = "flexible"
duration = 20.0
[agents]
{positions}
special = 0
[controller]
warmup = {WARMUP_S}
# The timeout counts from the end of the warm-up: a fixed one here.
warmup_tolerance = 0
recovery_timeout = {recovery_timeout}
"#,
        positions = common::OCTAHEDRON
    );
    Scenario::from_toml_str(&text, "flexible", &[]).expect("valid")
}

/// Every pair within range is measured except robot 5's links to all but robot 3: robot 5
/// hangs on one range, so no motion of the others makes the sensed graph rigid.
fn measurements(positions: &[Vec3], i: usize, tick: u64, dt: f64) -> Measurements {
    common::measurements(positions, i, tick, dt, 0, |i, j| {
        !((i == 5 || j == 5) && i != 3 && j != 3)
    })
}

struct Trace {
    /// First time every agent's λ̂7 was at or below λmin after the warm-up.
    all_low_at: Option<f64>,
    /// First time every agent broadcast `holding`.
    all_holding_at: Option<f64>,
    /// Largest command of any agent after `all_holding_at`, and before it (after the
    /// warm-up).
    command_after: f64,
    command_before: f64,
}

/// Steps the six agents on the fixed framework for `seconds` (the commands are not
/// applied: the check is what the agents decide, not where the robots go).
fn run(scenario: &Scenario, seconds: f64) -> Trace {
    let positions = scenario.start_positions();
    let lambda_min = scenario.potential.lambda_min;
    let mut agents: Vec<Agent> = (0..6)
        .map(|i| common::agent(scenario, i, positions[i] - positions[0]))
        .collect();
    let dt = 1.0 / scenario.rates.agent_hz;
    let mut states: Vec<AgentState> = agents.iter().map(|a| *a.state()).collect();
    let mut trace = Trace {
        all_low_at: None,
        all_holding_at: None,
        command_after: 0.0,
        command_before: 0.0,
    };
    for tick in 0..(seconds / dt) as u64 {
        let time = tick as f64 * dt;
        let previous = states.clone();
        let mut largest = 0.0_f64;
        for (i, agent) in agents.iter_mut().enumerate() {
            let out = agent.step(dt, &measurements(&positions, i, tick, dt), &previous);
            largest = largest.max(out.command.norm());
            states[i] = out.state;
        }
        if time >= WARMUP_S
            && trace.all_low_at.is_none()
            && states.iter().all(|s| s.estimates.lambda7_hat <= lambda_min)
        {
            trace.all_low_at = Some(time);
        }
        if trace.all_holding_at.is_none() && states.iter().all(|s| s.holding) {
            trace.all_holding_at = Some(time);
        }
        match trace.all_holding_at {
            Some(_) => trace.command_after = trace.command_after.max(largest),
            None if time >= WARMUP_S => trace.command_before = trace.command_before.max(largest),
            None => {}
        }
    }
    trace
}

#[test]
fn a_team_that_cannot_restore_rigidity_holds_position_after_the_timeout() {
    let trace = run(&scenario(TIMEOUT_S), 8.0);
    let low = trace
        .all_low_at
        .expect("lambda7_hat falls below lambda_min");
    let holding = trace
        .all_holding_at
        .expect("every agent holds position after the timeout");
    // Each agent counts from its own first low step, which is no later than the team's.
    assert!(
        holding >= WARMUP_S + TIMEOUT_S && holding <= low + TIMEOUT_S + 0.01,
        "held at {holding} s, lambda7_hat low from {low} s, timeout {TIMEOUT_S} s"
    );
    assert!(
        trace.command_before > 0.05,
        "before giving up the controller tries: largest command {} m/s",
        trace.command_before
    );
    assert_eq!(trace.command_after, 0.0, "holding commands zero velocity");
}

#[test]
fn with_no_recovery_timeout_the_team_never_gives_up() {
    let trace = run(&scenario(0.0), 8.0);
    assert!(trace.all_low_at.is_some());
    assert!(trace.all_holding_at.is_none());
}
