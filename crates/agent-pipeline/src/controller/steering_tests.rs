//! Team steering's intent against the averages it is built from.

use super::*;
use crate::consensus::consensus_inputs;

fn config(steered: bool, steering: Steering) -> AgentConfig {
    let mut scenario = scenario::Scenario::from_toml_str(
        r#"
        [agents]
        positions = [[0,0,2],[4,0,2],[0,4,2],[0,0,6],[4,4,6]]
        [potential]
        lambda_min = 0.01
        [[operators]]
        agent = 0
        max_speed = 0.3
        [[operators]]
        agent = 1
        max_speed = 0.4
        "#,
        "test",
        &[],
    )
    .unwrap();
    scenario.controller.steering = steering;
    let mut cfg = AgentConfig::from_scenario(&scenario, if steered { 0 } else { 3 });
    assert_eq!(cfg.steered, steered);
    cfg.steered = steered;
    cfg
}

/// The team averages of the steering channels, as the consensus converges to them.
fn averages(inputs: &[(Vec3, bool)]) -> [f64; CHANNELS] {
    let mut z = [0.0; CHANNELS];
    for (steer, operated) in inputs {
        let u = consensus_inputs(
            &Vec3::zeros(),
            &Vec3::zeros(),
            0.0,
            0.0,
            &Vec3::zeros(),
            steer,
            *operated,
        );
        for c in 0..CHANNELS {
            z[c] += u[c] / inputs.len() as f64;
        }
    }
    z
}

#[test]
fn a_follower_takes_the_operators_mean_input_and_an_operator_its_own() {
    let a = Vec3::new(0.3, 0.0, 0.0);
    let b = Vec3::new(0.1, 0.2, 0.0);
    let none = (Vec3::zeros(), false);
    let z = averages(&[(a, true), (b, true), none, none, none]);
    let follower = intent(&config(false, Steering::Team), &z, &Vec3::zeros());
    assert!((follower - (a + b) / 2.0).norm() < 1e-12, "{follower}");
    // An operated robot keeps its own operator's input.
    let own = intent(&config(true, Steering::Team), &z, &a);
    assert_eq!(own, a);
    // The paper's steering: a follower has no intent.
    let paper = intent(&config(false, Steering::Individual), &z, &Vec3::zeros());
    assert_eq!(paper, Vec3::zeros());
    // Opposite operators (a split) cancel out.
    let z = averages(&[(a, true), (-a, true), none, none, none]);
    let split = intent(&config(false, Steering::Team), &z, &Vec3::zeros());
    assert!(split.norm() < 1e-12);
}

#[test]
fn the_mean_input_is_bounded_and_waits_for_an_operator() {
    // A consensus transient that overshoots: bounded by the fastest operator (0.4).
    let mut z = [0.0; CHANNELS];
    z[OPERATED] = 0.4;
    z[STEER] = 2.0;
    let v = intent(&config(false, Steering::Team), &z, &Vec3::zeros());
    assert!((v.norm() - 0.4).abs() < 1e-12, "{v}");
    // Less than half an operator heard of (n = 5: avg(o) ≤ 0.1): nothing.
    z[OPERATED] = 0.09;
    assert_eq!(
        intent(&config(false, Steering::Team), &z, &Vec3::zeros()),
        Vec3::zeros()
    );
}

#[test]
fn the_level_rate_is_shared_out_whole() {
    // Σ_i β_i / α_f = 1 in both modes: two operators of five robots.
    for steering in [Steering::Team, Steering::Individual] {
        let total = 2.0 * config(true, steering).level_share()
            + 3.0 * config(false, steering).level_share();
        assert!((total - 1.0).abs() < 1e-12, "{steering:?}: {total}");
    }
}
