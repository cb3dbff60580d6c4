//! The motion figures against trajectories whose answer is known by hand.

use messages::Vec3;
use rundir::metrics::{
    Estimate, InstantInput, centred_moving_average, motion_figures, oscillation_index,
};

#[test]
fn a_straight_path_at_any_speed_does_not_oscillate() {
    // Accelerating along a line: the smoothed path is the same line, end to end.
    let path: Vec<Vec3> = (0..200)
        .map(|k| {
            let t = k as f64 / 50.0;
            Vec3::new(1.0, 2.0, 3.0) + (0.2 * t + 0.05 * t * t) * Vec3::new(3.0, -4.0, 0.0) / 5.0
        })
        .collect();
    assert!(oscillation_index(&path, 50.0).abs() < 1e-12);
    let still = vec![Vec3::new(0.5, 0.5, 2.0); 100];
    assert_eq!(oscillation_index(&still, 50.0), 0.0);
}

#[test]
fn the_moving_average_shrinks_its_window_at_the_ends() {
    let path: Vec<Vec3> = [0.0, 3.0, 6.0, 30.0, 12.0]
        .iter()
        .map(|&x| Vec3::new(x, 0.0, 0.0))
        .collect();
    let s = centred_moving_average(&path, 2);
    let xs: Vec<f64> = s.iter().map(|v| v.x).collect();
    // radius 0, 1, 2, 1, 0: (0), (0+3+6)/3, (0+3+6+30+12)/5, (6+30+12)/3, (12).
    assert_eq!(xs, [0.0, 3.0, 51.0 / 5.0, 16.0, 12.0]);
}

#[test]
fn a_robot_pulsing_back_and_forth_scores_its_extra_distance() {
    // y_k = (−1)^k a at 10 Hz, 41 samples: the 2 s window is 10 samples either side. The
    // path is 40·2a long. The average of y over k − r..=k + r is (−1)^(k+r) a/(2r + 1)
    // (an odd number of alternating terms), r = min(10, k, 40 − k), and the smoothed
    // path is the sum of the steps between those averages.
    let a = 0.5;
    let n = 41;
    let path: Vec<Vec3> = (0..n)
        .map(|k| Vec3::new(0.0, if k % 2 == 0 { a } else { -a }, 1.0))
        .collect();
    let y = |k: usize| {
        let r = 10.min(k).min(n - 1 - k);
        let sign = if (k + r).is_multiple_of(2) { 1.0 } else { -1.0 };
        sign * a / (2 * r + 1) as f64
    };
    let smoothed: f64 = (0..n - 1).map(|k| (y(k + 1) - y(k)).abs()).sum();
    let real = (n - 1) as f64 * 2.0 * a;
    let expected = (real - smoothed) / smoothed.max(1.0);
    let index = oscillation_index(&path, 10.0);
    assert!((index - expected).abs() < 1e-12, "{index} vs {expected}");
    // 40 m flown for a smoothed path of under 2 m: the index is large.
    assert!(index > 10.0, "{index}");
}

#[test]
fn motion_figures_take_the_median_and_the_centroid_displacement() {
    let line = |dx: f64| -> Vec<Vec3> {
        (0..50)
            .map(|k| Vec3::new(dx * k as f64, 0.0, 0.0))
            .collect()
    };
    let zigzag: Vec<Vec3> = (0..50)
        .map(|k| Vec3::new(0.1 * k as f64, if k % 2 == 0 { 0.2 } else { -0.2 }, 0.0))
        .collect();
    let paths = vec![line(0.1), zigzag.clone(), line(0.1)];
    let f = motion_figures(&paths, 10.0);
    assert_eq!(f.oscillation_median, 0.0);
    assert!((f.oscillation_max - oscillation_index(&zigzag, 10.0)).abs() < 1e-15);
    assert!(f.oscillation_max > 0.5);
    // Every robot ends 4.9 m further along x; the zig-zag's last sample is at y = −0.2.
    let expected = Vec3::new(4.9, (-0.2 - 0.2) / 3.0, 0.0).norm();
    assert!((f.centroid_displacement - expected).abs() < 1e-12);
}

/// e_λ is the error of estimating the live team's rigidity eigenvalue: instants where the
/// team is not rigid (λ7 ≈ 1e-14 after a death) have none, and would only blow e_λ / λ7
/// up (the issue measured 1.1e13); they are left out of the e_λ figures.
#[test]
fn e_lambda_figures_count_only_instants_where_the_live_team_is_rigid() {
    use rundir::metrics::{Accumulator, instant_figures};
    let positions = [
        Vec3::zeros(),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let live = [true; 3];
    let estimates = estimates_at(&positions, 10.5, 0.6);
    let mut accumulator = Accumulator::new(0.0, 5.0, 10.0);
    // λ7 = 0.3 < 0.1 λmin: rigidity lost, so no relative error (10.2 / 0.3 = 3400 % would
    // say nothing of the estimator); the absolute error still counts.
    for (k, lambda7) in [10.0, 10.0, 1e-14, 1e-14, 0.3].into_iter().enumerate() {
        let input = instant(k as f64 * 0.1, lambda7, &positions, &live, &estimates);
        let figures = instant_figures(&input);
        assert_eq!(figures.e_lambda_rel.is_nan(), lambda7 < 0.5, "{lambda7}");
        accumulator.push(&input, &figures);
    }
    let f = accumulator.finish();
    assert!(
        (f.e_lambda_rel_mean - 0.05).abs() < 1e-12,
        "{}",
        f.e_lambda_rel_mean
    );
    assert!((f.e_lambda_mean - (0.5 + 0.5 + 10.2) / 3.0).abs() < 1e-12);
    // λ7 itself still says rigidity was lost.
    assert_eq!(f.lambda7_below_min_fraction, 0.6);
    // The certificate 0.6 covers the error 0.5 at the two rigid instants, not 10.2 at
    // λ7 = 0.3; bound / error is 1.2, 1.2 and 0.06, so the median is 1.2.
    assert!(
        (f.certificate_coverage - 2.0 / 3.0).abs() < 1e-12,
        "{}",
        f.certificate_coverage
    );
    assert!(
        (f.certificate_ratio_median - 1.2).abs() < 1e-12,
        "{}",
        f.certificate_ratio_median
    );
}

/// An estimate for each robot at `positions`, every one with λ̂7 = `lambda7_hat` and
/// the certificate `lambda7_bound` (λ̂8 = 12).
fn estimates_at(positions: &[Vec3], lambda7_hat: f64, lambda7_bound: f64) -> Vec<Option<Estimate>> {
    positions
        .iter()
        .map(|&position| {
            Some(Estimate {
                position,
                lambda7_hat,
                lambda8_hat: 12.0,
                lambda7_bound,
            })
        })
        .collect()
}

/// One logged instant of a team at rest at `positions` (its references), all of it
/// `live`, with true λ7 `lambda7` (λ8 = 12, λmin = 5, robot 0 special).
fn instant<'a>(
    time: f64,
    lambda7: f64,
    positions: &'a [Vec3],
    live: &'a [bool],
    estimates: &'a [Option<Estimate>],
) -> InstantInput<'a> {
    InstantInput {
        time,
        lambda7,
        lambda8: 12.0,
        positions,
        references: positions,
        live,
        estimates,
        special: 0,
        lambda_min: 5.0,
    }
}

#[test]
fn the_estimate_converges_at_the_first_instant_under_five_percent() {
    use rundir::metrics::{Accumulator, instant_figures};
    let positions = [Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0)];
    let live = [true; 2];
    // λ7 = 10 at `time`, every λ̂7 at `hat`, into `accumulator`.
    let push = |accumulator: &mut Accumulator, time: f64, hat: f64| {
        let estimates = estimates_at(&positions, hat, 1.0);
        let input = instant(time, 10.0, &positions, &live, &estimates);
        accumulator.push(&input, &instant_figures(&input));
    };
    let mut accumulator = Accumulator::new(2.0, 5.0, 10.0);
    // λ̂7 at 20, 11, 10.5 (exactly 5 %, not under), 10.4 (4 %), then 12 again.
    // A later rise does not undo the instant; the warm-up (2 s) does not hide it.
    for (k, hat) in [20.0, 11.0, 10.5, 10.4, 12.0].into_iter().enumerate() {
        push(&mut accumulator, k as f64 * 0.5, hat);
    }
    assert_eq!(accumulator.finish().e_lambda_converged_s, 1.5);
    // Never under: NaN, not the run's end.
    let mut never = Accumulator::new(0.0, 5.0, 10.0);
    push(&mut never, 0.0, 20.0);
    assert!(never.finish().e_lambda_converged_s.is_nan());
}

/// The live team follows the events strictly before an instant: a death ends an agent's
/// membership and a rejoin restores it; a robot held at hover stays in for the
/// membership timeout (a CPU blip) and leaves after it until its commands are back.
#[test]
fn the_live_team_follows_deaths_rejoins_and_long_holds() {
    use messages::events::{Event, EventKind};
    use rundir::metrics::live_team;
    let event = |time: f64, kind: EventKind| Event {
        time,
        kind,
        detail: String::new(),
    };
    let events = [
        event(1.0, EventKind::AgentDied { agent: 1 }),
        event(2.0, EventKind::AgentRejoined { agent: 1 }),
        event(3.0, EventKind::CommandsStalled { agent: 2 }),
        event(4.0, EventKind::CommandsResumed { agent: 2 }),
    ];
    let timeout = messages::MEMBER_TIMEOUT_S;
    assert_eq!(
        live_team(&events, 3, 1.0),
        [true, true, true],
        "not before it"
    );
    assert_eq!(live_team(&events, 3, 1.5), [true, false, true]);
    assert_eq!(live_team(&events, 3, 2.5), [true, true, true]);
    assert_eq!(
        live_team(&events, 3, 3.0 + timeout / 2.0),
        [true, true, true]
    );
    assert_eq!(
        live_team(&events, 3, 3.0 + 2.0 * timeout),
        [true, true, false]
    );
    assert_eq!(live_team(&events, 3, 4.5), [true, true, true]);
    // Events of agents beyond the team are ignored, not a panic.
    let foreign = [event(0.5, EventKind::AgentDied { agent: 7 })];
    assert_eq!(live_team(&foreign, 3, 1.0), [true, true, true]);
}
