//! The estimators' first steps on small, dense teams of the generated suite, with the
//! derived gains (`k_I = 0.7 k_P` on the ideal channel). Before the consensus has averaged
//! anything each agent's averages are its own moments, and its Gram estimate can be near
//! singular: the null-space projection read from them is held to what a projector can give
//! (`‖(P v̂)_i‖ ≤ ‖v̂‖`, docs/design/estimation.md). Unheld, these three starts read a
//! projection a hundred times v̂'s length in their first steps, the normalisation's
//! explicit step went unstable, and every run diverged within 20 ms.

use scenario::generate::{Family, Motion, OPERATOR_SPEED, Room, Spec, generate};

#[test]
fn small_dense_teams_start_without_diverging() {
    for (family, room, motion, n, seed) in [
        (Family::Lattice, Room::Lamps, Motion::Dive, 8, 4),
        (Family::Ring, Room::Forest, Motion::Dive, 6, 3),
        (Family::Sphere, Room::Wall, Motion::Swap, 8, 4),
    ] {
        let spec = Spec {
            family,
            room,
            motion,
            n,
            seed,
            duration: 40.0,
            operator_speed: OPERATOR_SPEED,
        };
        let generated = generate(&spec).unwrap_or_else(|e| panic!("{}: {e}", spec.name()));
        let scenario = scenario::Scenario::from_toml_str(
            &generated.toml,
            &generated.name,
            &["duration=3".to_string()],
        )
        .unwrap();
        let c = scenario.consensus;
        assert!(
            (c.k_i - 0.7 * c.k_p).abs() < 1e-9 * c.k_p,
            "the derived ratio"
        );
        let dir = tempfile::tempdir().unwrap();
        let stop = std::sync::atomic::AtomicBool::new(false);
        let summary = sim::run(&scenario, &sim::RunOptions::quiet(dir.path(), &stop))
            .unwrap_or_else(|e| panic!("{}: {e}", generated.name));
        assert!(
            summary.completed,
            "{}: {}",
            generated.name, summary.exit_reason
        );
        // Warm-up included: the estimate settles within the first second.
        assert!(
            summary.e_lambda_rel_mean < 0.01,
            "{}: e_lambda rel mean {}",
            generated.name,
            summary.e_lambda_rel_mean
        );
    }
}
