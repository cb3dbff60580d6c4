//! A slice of the generated suite (`swarm generate`, `swarm batch DIR`) in CI: operators
//! at full speed for the whole run pushing a robot through a teammate, swapping places,
//! diving at the floor and driving into a pillar, at 8 to 20 robots, with the project's
//! defaults (derived gains and barrier levels, the safety filter). Each run must be
//! sound (true λ7 above λmin throughout, no collision), keep every pair at least
//! `weights.min_clearance` apart and fly smooth paths (oscillation median ≤ 0.05). The
//! law alone is checked with the oracle on the pushes. The whole suite is
//! `scripts/suite.sh` (docs/guide/suites.md).

use scenario::generate::{Family, Motion, OPERATOR_SPEED, Room, Spec, generate};

fn load(spec: &Spec, overrides: &[&str]) -> scenario::Scenario {
    let generated = generate(spec).unwrap_or_else(|e| panic!("{}: {e}", spec.name()));
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    scenario::Scenario::from_toml_str(&generated.toml, &generated.name, &overrides).unwrap()
}

fn run_loaded(spec: &Spec, scenario: &scenario::Scenario) -> rundir::Summary {
    sim::check_start(scenario).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    sim::run(scenario, &sim::RunOptions::quiet(dir.path(), &stop))
        .unwrap_or_else(|e| panic!("{}: {e}", spec.name()))
}

fn run(spec: &Spec, overrides: &[&str]) -> rundir::Summary {
    run_loaded(spec, &load(spec, overrides))
}

fn spec(family: Family, room: Room, motion: Motion, n: usize, seed: u64) -> Spec {
    Spec {
        family,
        room,
        motion,
        n,
        seed,
        duration: 40.0,
        operator_speed: OPERATOR_SPEED,
    }
}

fn assert_sound(spec: &Spec, s: &rundir::Summary, what: &str) {
    let name = format!("{} ({what})", spec.name());
    assert!(s.completed, "{name}: {}", s.exit_reason);
    assert!(s.failures.is_empty(), "{name}: {:?}", s.failures);
    assert!(
        s.lambda7_min > s.lambda_min,
        "{name}: lambda7 min {} <= lambda_min {}",
        s.lambda7_min,
        s.lambda_min
    );
    assert!(
        s.min_pair_distance >= 1.0,
        "{name}: min pair distance {} below min_clearance",
        s.min_pair_distance
    );
    assert!(
        s.oscillation_median <= 0.05,
        "{name}: oscillation median {}",
        s.oscillation_median
    );
}

fn slice() -> Vec<Spec> {
    vec![
        spec(Family::Blob, Room::Forest, Motion::PushTeammate, 12, 1),
        spec(Family::Blob, Room::Forest, Motion::PushTeammate, 12, 3),
        spec(Family::Lattice, Room::Pillar, Motion::PushTeammate, 20, 1),
        spec(Family::Sphere, Room::Lamps, Motion::PushTeammate, 20, 2),
        spec(Family::Ring, Room::None, Motion::Swap, 12, 1),
        spec(Family::Lattice, Room::Forest, Motion::Swap, 20, 1),
        spec(Family::Blob, Room::Pillar, Motion::Dive, 12, 2),
        spec(Family::Blob, Room::Pillar, Motion::PushObstacle, 8, 1),
        spec(Family::Sphere, Room::Wall, Motion::Split, 8, 1),
    ]
}

#[test]
fn a_slice_of_the_generated_suite_is_sound_and_smooth_decentralized() {
    for spec in slice() {
        let s = run(&spec, &[]);
        assert_sound(&spec, &s, "projected estimate");
    }
}

#[test]
fn the_law_alone_holds_the_pushes_with_the_truth() {
    for spec in slice().iter().filter(|s| s.motion == Motion::PushTeammate) {
        let s = run(spec, &["estimator.mode=oracle"]);
        assert_sound(spec, &s, "oracle");
    }
}

/// The slice can fail: without the safety filter (the rate-shaped law alone, the
/// followers making up for the operators through the consensus) two operators swapping
/// places at their `max_speed` of 1 m/s in a 12-robot blob take true λ7 to zero
/// (measured: 1.1e-4 of λmin); with the filter the same run keeps it at 2.49 λmin. (At the
/// suite's 0.3 m/s the whole gradient and the estimate hold every push and swap of 8–20
/// robots even without the filter.)
#[test]
fn without_the_filter_operators_at_full_speed_break_rigidity() {
    let mut spec = spec(Family::Blob, Room::Pillar, Motion::Swap, 12, 1);
    spec.operator_speed = 1.0;
    let s = run(&spec, &["controller.safety_filter=false"]);
    assert!(
        s.lambda7_min <= s.lambda_min,
        "lambda7 min {} above lambda_min {}: the swap no longer tests the filter",
        s.lambda7_min,
        s.lambda_min
    );
    let s = run(&spec, &[]);
    assert_sound(&spec, &s, "with the filter");
}

/// Team steering (`controller.steering = "team"`): operators going east in the open carry
/// the whole team with them at every size — the centroid moves at least 0.8 of the
/// operated robots' mean displacement — and the team stays sound.
#[test]
fn team_steering_carries_the_team_east_at_every_size() {
    for n in [6, 12, 24, 48] {
        let mut spec = spec(Family::Lattice, Room::None, Motion::East, n, 1);
        spec.duration = 20.0;
        let s = run(&spec, &["controller.steering=team"]);
        assert_sound(&spec, &s, "team steering");
        assert!(
            s.follow_ratio >= 0.8,
            "{}: follow ratio {}",
            spec.name(),
            s.follow_ratio
        );
        // Without team steering the same operators move a large team far less.
        if n == 48 {
            let paper = run(&spec, &[]);
            assert!(
                paper.follow_ratio < 0.5,
                "individual: {}",
                paper.follow_ratio
            );
        }
    }
}

/// Team steering into the floor: the operators dive the lower layer of an 8-robot lattice
/// under lamps into the floor, where the safety filter stops it. Told of the dive whole,
/// the upper layer went on pressing down against the rigidity term and the team wandered
/// at the barrier level (oscillation median 0.135); told only what the operated robots
/// can do (`controller::broadcast_intent`), it comes to rest (0.018).
#[test]
fn team_steering_into_the_floor_comes_to_rest() {
    let spec = spec(Family::Lattice, Room::Lamps, Motion::Dive, 8, 1);
    let s = run(&spec, &["controller.steering=team"]);
    assert_sound(&spec, &s, "team steering");
    assert!(s.oscillation_median <= 0.03, "{}", s.oscillation_median);
}

/// Team steering past lamps: a 6-robot sphere going east, one follower with two links
/// whose sight lines pass a lamp. Carried on by the team's intent it stayed behind,
/// pulsing, while the operators stretched the team to the sensing range, and the lagging
/// estimate let λ7 through λmin (0.885 λmin); with the intent's part that closes those
/// lines taken away (`controller::clear_of_sight_lines`) the run holds 1.35 λmin.
#[test]
fn team_steering_past_lamps_keeps_the_sight_lines_and_rigidity() {
    let spec = spec(Family::Sphere, Room::Lamps, Motion::East, 6, 1);
    let s = run(&spec, &["controller.steering=team"]);
    assert_sound(&spec, &s, "team steering");
    assert!(
        s.lambda7_min >= 1.2 * s.lambda_min,
        "lambda7 min {} / lambda_min {}",
        s.lambda7_min,
        s.lambda_min
    );
    assert!(s.follow_ratio >= 0.8, "follow ratio {}", s.follow_ratio);
}

/// The estimators' first steps on small, dense teams, with the derived gains (`k_I = 0.7
/// k_P` on the ideal channel). Before the consensus has averaged anything each agent's
/// averages are its own moments, and its Gram estimate can be near singular: the
/// null-space projection read from them is held to what a projector can give
/// (`‖(P v̂)_i‖ ≤ ‖v̂‖`, docs/design/estimation.md). Unheld, these three starts read a
/// projection a hundred times v̂'s length in their first steps, the normalisation's
/// explicit step went unstable, and every run diverged within 20 ms.
#[test]
fn small_dense_teams_start_without_diverging() {
    for spec in [
        spec(Family::Lattice, Room::Lamps, Motion::Dive, 8, 4),
        spec(Family::Ring, Room::Forest, Motion::Dive, 6, 3),
        spec(Family::Sphere, Room::Wall, Motion::Swap, 8, 4),
    ] {
        let scenario = load(&spec, &["duration=3"]);
        let c = scenario.consensus;
        assert!(
            (c.k_i - 0.7 * c.k_p).abs() < 1e-9 * c.k_p,
            "the derived ratio"
        );
        let summary = run_loaded(&spec, &scenario);
        let name = spec.name();
        assert!(summary.completed, "{name}: {}", summary.exit_reason);
        // After the 2 s warm-up the estimate is within 1 %.
        assert!(
            summary.e_lambda_rel_mean < 0.01,
            "{name}: e_lambda rel mean {}",
            summary.e_lambda_rel_mean
        );
    }
}
