//! Property test: whatever reaches an agent — NaN or infinite ranges, negative ranges,
//! links to itself or to ids outside the team, neighbour broadcasts with NaN fields or
//! foreign ids, stale or future ticks — its step never panics and what it broadcasts and
//! commands stays finite.

use agent_pipeline::{AgentState, LinkMeasurement, Measurements, boot_agent};
use proptest::prelude::*;
use rigidity::Vec3;
use scenario::Scenario;

fn scenario() -> Scenario {
    Scenario::load(
        std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/paper-six-quadrotors.toml"
        )),
        &[],
    )
    .unwrap()
}

/// Ordinary numbers, edge cases and garbage.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 0.1f64..8.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(-1.0),
        1 => Just(0.0),
        1 => Just(1e300),
    ]
}

fn vector() -> impl Strategy<Value = Vec3> {
    (number(), number(), number()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn link() -> impl Strategy<Value = LinkMeasurement> {
    (
        0usize..9,
        number(),
        proptest::option::of(number()),
        vector(),
    )
        .prop_map(
            |(partner, range, los_clearance, los_gradient)| LinkMeasurement {
                partner,
                range,
                los_clearance,
                los_gradient,
            },
        )
}

fn measurements() -> impl Strategy<Value = Measurements> {
    (
        0u64..1_000_000,
        proptest::collection::vec(link(), 0..8),
        proptest::option::of((number(), vector())),
        proptest::collection::vec((0usize..9, vector()), 0..4),
        vector(),
    )
        .prop_map(
            |(tick, links, obstacle_clearance, relative_positions, operator_input)| Measurements {
                tick,
                time: tick as f64 * 1e-3,
                links,
                obstacle_clearance,
                relative_positions,
                operator_input,
            },
        )
}

/// A broadcast of agent `id` (possibly foreign) at a random tick, some fields garbage.
fn broadcast(base: AgentState) -> impl Strategy<Value = AgentState> {
    (
        0usize..9,
        0u64..2_000_000,
        vector(),
        vector(),
        number(),
        number(),
    )
        .prop_map(move |(id, tick, position, eigenvector, lambda7_hat, z)| {
            let mut s = base;
            s.id = id;
            s.tick = tick;
            s.position = position;
            s.eigenvector = eigenvector;
            s.estimates.lambda7_hat = lambda7_hat;
            s.estimates.consensus_z[0] = z;
            s
        })
}

fn finite(s: &AgentState) -> bool {
    s.is_finite()
        && s.estimates
            .consensus_z
            .iter()
            .chain(&s.estimates.consensus_w)
            .all(|x| x.is_finite())
        && s.estimates.collision_factor.is_finite()
}

proptest! {
    // A fixed seed: the same cases on every run and every machine (reproducible CI).
    #![proptest_config(ProptestConfig { rng_seed: proptest::test_runner::RngSeed::Fixed(1), ..ProptestConfig::with_cases(128) })]

    #[test]
    fn garbage_in_never_panics_and_never_poisons_the_agent(
        id in 0usize..6,
        ticks in proptest::collection::vec(
            (measurements(), proptest::collection::vec(broadcast(boot_agent(&scenario(), 1).state().to_owned()), 0..8)),
            1..6,
        ),
    ) {
        let scenario = scenario();
        let mut agent = boot_agent(&scenario, id);
        for (m, states) in &ticks {
            let out = agent.step(1e-3, m, states);
            prop_assert!(finite(&out.state), "state poisoned by {m:?}");
            prop_assert!(out.command.iter().all(|x| x.is_finite()), "command {:?}", out.command);
        }
    }
}
