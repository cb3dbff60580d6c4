use super::*;

fn sound() -> Summary {
    Summary {
        scenario: "s".into(),
        seed: 1,
        estimator: "projected".into(),
        completed: true,
        exit_reason: "completed".into(),
        exit: crate::RunEnd::Completed,
        lambda_min: 7.5,
        lambda7_min: 8.0,
        lambda7_below_min_fraction: 0.0,
        lambda_gap_min: 0.5,
        lambda_gap_small_fraction: 0.0,
        oscillation_median: 0.01,
        oscillation_max: 0.02,
        centroid_displacement: 10.0,
        follow_ratio: 0.5,
        team_speed: 0.1,
        operated_speed: 0.2,
        e_lambda_mean: 0.01,
        e_lambda_p95: 0.02,
        e_lambda_rel_mean: 0.001,
        e_lambda_rel_p95: 0.003,
        e_lambda8_rel_mean: 0.01,
        e_lambda8_rel_p95: 0.02,
        certificate_coverage: 0.99,
        certificate_ratio_median: 1.5,
        e_lambda_converged_s: 0.3,
        position_error_mean: 0.01,
        position_error_max: 0.05,
        tracking_error_mean: 0.01,
        tracking_error_max: 0.02,
        min_pair_distance: 2.5,
        collisions: 0,
        edges_min: 13,
        edges_max: 15,
        edge_losses: 0,
        edge_losses_range: 0,
        edge_losses_occlusion: 0,
        edge_gains: 0,
        duration_s: 10.0,
        wall_s: 0.1,
        realtime_factor: 100.0,
        recoveries: Vec::new(),
        recovery_longest_s: 0.0,
        failures: Vec::new(),
        state_message_bytes: 1280,
        comms_bytes_per_robot_per_s: 1.28e6,
        comms: None,
        messages: None,
    }
}

/// A dip below λmin is a bounded recovery only when it begins within a second after
/// a change of the live team and lasts at most ten; otherwise rigidity was lost.
#[test]
fn dips_after_a_team_change_are_recoveries_and_others_are_not() {
    let dips = [[20.1, 22.0], [30.0, 31.0], [40.5, 52.0]];
    let found = recoveries(&dips, &[20.0, 40.0], false);
    let bounded: Vec<bool> = found.iter().map(|r| r.after_team_change).collect();
    // 30 s: no change before it; 40.5 s: after one, but 11.5 s long.
    assert_eq!(bounded, [true, false, false]);
    // A dip the run ends in is no recovery, however soon after a change it began.
    let open = recoveries(&[[20.1, 22.0]], &[20.0], true);
    assert!(!open[0].after_team_change);
    assert!((found[0].length_s - 1.9).abs() < 1e-12);
    let recovered = Summary {
        lambda7_below_min_fraction: 0.02,
        recoveries: found[..1].to_vec(),
        ..sound()
    };
    assert!(recovered.failures_of().is_empty());
    let mut lost = Summary {
        lambda7_below_min_fraction: 0.02,
        recoveries: found,
        ..sound()
    };
    lost.failures = lost.failures_of();
    assert_eq!(lost.failures, [Failure::RigidityLost]);
    let line = lost.failure_line().unwrap();
    assert!(line.contains("from t = 30.00 s for 1.00 s"), "{line}");
}

#[test]
fn failures_name_each_unsound_figure_and_only_those() {
    assert!(sound().failures_of().is_empty());
    assert_eq!(sound().failure_line(), None);
    // A short run has no estimator sample: NaN is not a divergence.
    let short = Summary {
        e_lambda_rel_p95: f64::NAN,
        position_error_max: f64::NAN,
        ..sound()
    };
    assert!(short.failures_of().is_empty());
    let blind = Summary {
        e_lambda_rel_p95: 1.0000001,
        ..sound()
    };
    assert!(
        blind.failures_of().is_empty(),
        "lambda_hat = 0 is not diverging"
    );

    let lost = Summary {
        lambda7_min: 6.0,
        lambda7_below_min_fraction: 0.05,
        ..sound()
    };
    assert_eq!(lost.failures_of(), [Failure::RigidityLost]);
    let collided = Summary {
        collisions: 2,
        min_pair_distance: 0.3,
        ..sound()
    };
    assert_eq!(collided.failures_of(), [Failure::Collision]);
    for (rel, pos) in [
        (1.1e13, 0.05),
        (f64::INFINITY, 0.05),
        (0.01, f64::INFINITY),
        (10.5, 0.05),
    ] {
        let blown = Summary {
            e_lambda_rel_p95: rel,
            position_error_max: pos,
            ..sound()
        };
        assert_eq!(
            blown.failures_of(),
            [Failure::EstimateDiverged],
            "{rel} {pos}"
        );
    }
    let all = Summary {
        failures: vec![
            Failure::RigidityLost,
            Failure::Collision,
            Failure::EstimateDiverged,
        ],
        collisions: 1,
        ..lost
    };
    let line = all.failure_line().unwrap();
    for part in [
        "RIGIDITY LOST",
        "6.000",
        "COLLISION: 1",
        "ESTIMATE DIVERGED",
    ] {
        assert!(line.contains(part), "{part} missing from {line}");
    }
}
