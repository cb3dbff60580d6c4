//! The position estimator on a nearly flexible team: every agent stepped in lockstep on a
//! fixed framework with perfect ranges, from guesses off the truth, with the derived gains
//! (each agent's range term scaled to its links), the uniform scaling, and a given
//! momentum. The error that matters is along the soft deformation, which moves λ7 and
//! which the ranges barely see (docs/design/estimation.md).

mod common;

use agent_pipeline::{Agent, AgentState};
use rigidity::Vec3;
use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};
use scenario::{PositionScaling, Scenario};

/// The start of `blob-12-forest-push_teammate-s8` of the generated suite: λ7 ≈ 0.03
/// against λ8 ≈ 2.2 (weighted, without obstacles).
const BLOB: &str = "positions = [[-0.949, 0.773, 4.071], [3.107, -0.917, 5.525], [-0.225, 2.331, 2], [-2.384, 1.702, 6.693], [0.166, -3.118, 3.18], [3.715, 2.431, 4.171], [-0.043, 1.888, 7.226], [0.858, -0.857, 4.547], [2.393, -2.074, 8.081], [-2.393, -3.501, 2.045], [-2.931, 2.734, 4.125], [-1.314, -1.393, 8.37]]";
const N: usize = 12;
const SPECIAL: usize = 7;

fn scenario(sets: &[&str]) -> Scenario {
    let text = format!(
        r#"
name = "soft"
duration = 20.0
[agents]
special = {SPECIAL}
{BLOB}
[controller]
warmup = 19.0
"#
    );
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml_str(&text, "soft", &sets).expect("valid")
}

/// Each agent's estimate relative to the special agent's, against the truth's, after
/// `seconds`; and λ7 of the start's weights at those estimates.
fn run(scenario: &Scenario, seconds: f64) -> (f64, f64) {
    let truth = scenario.start_positions();
    // Guesses 0.15 m off, in directions that do not repeat.
    let guesses: Vec<Vec3> = (0..N)
        .map(|i| {
            let t = i as f64;
            truth[i] - truth[SPECIAL]
                + 0.15
                    * Vec3::new(
                        (1.7 * t).sin(),
                        (2.3 * t + 1.0).cos(),
                        (0.9 * t + 2.0).sin(),
                    )
        })
        .collect();
    let mut agents: Vec<Agent> = (0..N)
        .map(|i| common::agent(scenario, i, guesses[i]))
        .collect();
    let dt = 1.0 / scenario.rates.agent_hz;
    let mut states: Vec<AgentState> = agents.iter().map(|a| *a.state()).collect();
    for tick in 0..(seconds / dt).round() as u64 {
        let previous = states.clone();
        for (i, agent) in agents.iter_mut().enumerate() {
            let m = common::measurements(&truth, i, tick, dt, SPECIAL, |_, _| true);
            states[i] = agent.step(dt, &m, &previous).state;
        }
    }
    let estimates: Vec<Vec3> = states.iter().map(|s| s.position).collect();
    let error = (0..N)
        .map(|i| ((estimates[i] - estimates[SPECIAL]) - (truth[i] - truth[SPECIAL])).norm())
        .fold(0.0, f64::max);
    (error, lambda7(scenario, &truth, &estimates))
}

/// λ7 of the weights the true positions give, placed at `at`.
fn lambda7(scenario: &Scenario, truth: &[Vec3], at: &[Vec3]) -> f64 {
    let pairs = pair_weights(&scenario.weights, truth, &NoObstacles);
    weighted_framework(at.to_vec(), &pairs)
        .expect("a framework")
        .spectrum()
        .lambda7()
}

#[test]
fn a_nearly_flexible_teams_estimate_converges_along_its_soft_mode() {
    // The derived estimator: each agent's range term scaled to its links, no momentum.
    let derived = scenario(&[]);
    assert_eq!(derived.estimator.position_scaling, PositionScaling::Local);
    assert_eq!(derived.estimator.position_momentum, 0.0);
    let plain = scenario(&["estimator.position_scaling=\"uniform\""]);
    // A given momentum: the derived gains over 1 − β, the same stiff step.
    let momentum = scenario(&["estimator.position_momentum=0.8"]);
    let truth = derived.start_positions();
    let pairs = pair_weights(&derived.weights, &truth, &NoObstacles);
    let true_lambda7 = weighted_framework(truth.clone(), &pairs)
        .unwrap()
        .spectrum()
        .lambda7();
    assert!(
        true_lambda7 < 0.05,
        "the start is nearly flexible: λ7 = {true_lambda7}"
    );
    let shift = |l: f64| (l - true_lambda7).abs() / true_lambda7;
    // The soft mode's decay takes seconds: at 8 s the plain estimator's error has barely
    // moved (5.9 cm from 7.3 cm at 1 s), and λ7 at its estimates is 20 % off.
    let (error_plain, lambda7_plain) = run(&plain, 8.0);
    let (error_derived, lambda7_derived) = run(&derived, 8.0);
    let (error_momentum, lambda7_momentum) = run(&momentum, 8.0);
    assert!(error_plain.is_finite() && error_derived.is_finite() && error_momentum.is_finite());
    // All of this team's agents hear most of the others: the local scaling is close to
    // the uniform one here, and must be no worse.
    assert!(
        error_derived <= 1.1 * error_plain,
        "local {error_derived} m against uniform {error_plain} m"
    );
    // The momentum moves the soft mode at the plain rate over 1 − β = 0.2.
    assert!(
        error_momentum * 4.0 < error_plain,
        "momentum {error_momentum} m against plain {error_plain} m"
    );
    assert!(
        shift(lambda7_momentum) < 0.06 && shift(lambda7_plain) > 4.0 * shift(lambda7_momentum),
        "λ7 at the estimates: momentum {lambda7_momentum}, plain {lambda7_plain}, true {true_lambda7} (local {lambda7_derived})"
    );
}
