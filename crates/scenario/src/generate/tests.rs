use super::*;

#[test]
fn every_family_room_and_motion_gives_a_scenario_the_loader_accepts() {
    for (k, &motion) in Motion::ALL.iter().enumerate() {
        for (r, &room) in Room::ALL.iter().enumerate() {
            let family = Family::ALL[(k + r) % Family::ALL.len()];
            let n = [6, 8, 12, 20][(k + 2 * r) % 4];
            let spec = Spec {
                family,
                room,
                motion,
                n,
                seed: 1 + k as u64,
                duration: 40.0,
                operator_speed: OPERATOR_SPEED,
            };
            let g = generate(&spec).unwrap_or_else(|e| panic!("{}: {e}", spec.name()));
            assert_eq!(g.scenario.n(), n);
            assert_eq!(g.scenario.operators.len(), 2);
            // λmin is the stated share of the start's λ7, and the start is above it.
            let l7 = start_lambda7(&g.scenario.agents.positions).unwrap();
            let share = g.scenario.potential.lambda_min / l7;
            assert!(
                (share - LAMBDA_MIN_SHARE).abs() < 0.01,
                "{}: {share}",
                g.name
            );
        }
    }
}

#[test]
fn the_suite_covers_every_size_family_room_and_motion_with_three_seeds() {
    let specs = suite(&[6, 8, 12, 20, 32, 48], 3, 1, 40.0);
    assert!(specs.len() >= 144);
    for n in [6, 8, 12, 20, 32, 48] {
        for f in Family::ALL {
            assert!(specs.iter().any(|s| s.n == n && s.family == f), "{n} {f}");
        }
    }
    for m in Motion::ALL {
        for r in Room::ALL {
            assert!(
                specs.iter().any(|s| s.motion == m && s.room == r),
                "{m} {r}"
            );
        }
    }
    let names: std::collections::HashSet<String> = specs.iter().map(Spec::name).collect();
    assert_eq!(names.len(), specs.len(), "one file per scenario");
}

/// The world box is a simulation bound the agents do not sense: every robot's whole
/// reach — its start plus the operators' travel at their speed for the whole run, in
/// any direction — lies inside it, with 10 m to spare sideways and 5 m above, at the
/// suite's speed and at 1 m/s.
#[test]
fn the_world_box_holds_the_operators_whole_travel() {
    for speed in [OPERATOR_SPEED, 1.0] {
        for (k, &motion) in Motion::ALL.iter().enumerate() {
            let spec = Spec {
                family: Family::ALL[k % Family::ALL.len()],
                room: Room::ALL[k % Room::ALL.len()],
                motion,
                n: 12,
                seed: 1,
                duration: 40.0,
                operator_speed: speed,
            };
            let s = generate(&spec).unwrap().scenario;
            let reach = speed * spec.duration + 10.0;
            let (lo, hi) = (s.world.bounds_min, s.world.bounds_max);
            for p in s.start_positions() {
                for axis in 0..2 {
                    assert!(
                        p[axis] - reach >= lo[axis] && p[axis] + reach <= hi[axis],
                        "{} at {speed} m/s: robot at {p:?} in [{lo:?}, {hi:?}]",
                        spec.name()
                    );
                }
                let climb = speed * spec.duration + 5.0;
                assert!(p[2] + climb <= hi[2], "{}: ceiling {}", spec.name(), hi[2]);
            }
        }
    }
}

#[test]
fn generation_repeats_with_its_seed() {
    let spec = Spec {
        family: Family::Blob,
        room: Room::Forest,
        motion: Motion::Orbit,
        n: 12,
        seed: 4,
        duration: 40.0,
        operator_speed: OPERATOR_SPEED,
    };
    assert_eq!(generate(&spec).unwrap().toml, generate(&spec).unwrap().toml);
    let other = Spec { seed: 5, ..spec };
    assert_ne!(
        generate(&spec).unwrap().toml,
        generate(&other).unwrap().toml
    );
}
