//! λ7 and its eigenvector for the paper's six-agent (18 × 18) framework.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rigidity::weights::{NoObstacles, WeightParams, pair_weights, weighted_framework};
use rigidity::{Framework, Vec3, lambda7_gradient_weighted};

/// The default start: a regular octahedron of edge 4 m, 3 m above the floor, jittered.
fn octahedron() -> Vec<Vec3> {
    let a = 4.0 / 2.0_f64.sqrt();
    let jitter = [
        [0.12, -0.05, 0.21],
        [-0.3, 0.17, -0.08],
        [0.05, 0.26, -0.14],
        [-0.19, -0.11, 0.09],
        [0.22, 0.03, -0.27],
        [-0.07, -0.24, 0.16],
    ];
    [
        [a, 0.0, 0.0],
        [-a, 0.0, 0.0],
        [0.0, a, 0.0],
        [0.0, -a, 0.0],
        [0.0, 0.0, a],
        [0.0, 0.0, -a],
    ]
    .iter()
    .zip(jitter)
    .map(|(p, j)| Vec3::new(p[0] + j[0], p[1] + j[1], p[2] + j[2] + 3.0))
    .collect()
}

fn bench(c: &mut Criterion) {
    let positions = octahedron();
    let params = WeightParams::default();
    let pairs = pair_weights(&params, &positions, &NoObstacles);
    let framework = weighted_framework(positions.clone(), &pairs).unwrap();
    assert!(framework.spectrum().lambda7_is_simple());

    c.bench_function("lambda7+eigenvector 6 agents (18x18)", |b| {
        b.iter(|| {
            let spectrum = black_box(&framework).spectrum();
            black_box((spectrum.lambda7(), spectrum.rigidity_eigenvector()))
        })
    });
    let unit = Framework::complete(positions.clone(), 1.0).unwrap();
    c.bench_function("assemble 18x18 symmetric rigidity matrix", |b| {
        b.iter(|| black_box(&unit).symmetric_rigidity_matrix())
    });
    c.bench_function("weights + lambda7 + weighted gradient, 6 agents", |b| {
        b.iter(|| {
            let pairs = pair_weights(&params, black_box(&positions), &NoObstacles);
            let spectrum = weighted_framework(positions.clone(), &pairs)
                .unwrap()
                .spectrum();
            lambda7_gradient_weighted(&positions, &pairs, &spectrum.rigidity_eigenvector_blocks())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
