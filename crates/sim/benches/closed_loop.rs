//! One agent step (both estimator forms) and one lockstep tick of the default scenario.

use std::hint::black_box;
use std::path::Path;

use agent_pipeline::Measurements;
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use sim::Simulation;

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper-six-quadrotors.toml"
);

/// The default scenario advanced `seconds` into the run, so the agents are mid-flight.
fn running(overrides: &[&str], seconds: f64) -> (Simulation, f64, Vec<Measurements>) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let (scenario, _) = sim::load_checked(Path::new(CONFIG), &overrides).unwrap();
    let mut sim = Simulation::new(&scenario);
    let dt = 1.0 / scenario.rates.agent_hz;
    let mut measurements = Vec::new();
    for _ in 0..(seconds / dt) as usize {
        measurements = sim.tick();
    }
    assert!(sim.is_finite(), "the benchmark state must be a valid one");
    (sim, dt, measurements)
}

fn bench(c: &mut Criterion) {
    for (name, overrides) in [
        ("agent step, projected (default)", vec![]),
        // The paper's form is not stable in this closed loop at its default gains: time
        // it on a converged state with the team held in warm-up.
        (
            "agent step, paper",
            vec![
                "estimator.mode=paper",
                "rates.agent_hz=5000",
                "rates.physics_hz=5000",
                "controller.warmup=20",
            ],
        ),
    ] {
        let (sim, dt, measurements) = running(&overrides, 10.0);
        let (agent, measurements, broadcasts) = (
            &sim.team().agents()[2],
            &measurements[2],
            sim.team().states(),
        );
        c.bench_function(name, |b| {
            b.iter_batched(
                || agent.clone(),
                |mut a| black_box(a.step(dt, measurements, broadcasts)),
                BatchSize::SmallInput,
            )
        });
    }
    let (mut sim, _, _) = running(&[], 10.0);
    c.bench_function("lockstep tick, 6 agents + world (no logging)", |b| {
        b.iter(|| sim.tick())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
