//! The oracle's soft minimum over a wider cluster against finite differences, and the
//! reason it exists: where λ9 crosses λ8 the soft minimum of λ7 and λ8 has a kink, the
//! one over three eigenvalues does not.

use rand::{Rng, SeedableRng};
use rigidity::weights::{Obstacles, PointClearance, SegmentClearance, WeightParams};

use super::*;

/// The floor at z = 0, as world-sim gives it: in a robot's clearance, never in a line of
/// sight.
struct Floor;

impl Obstacles for Floor {
    fn point_clearance(&self, p: &Vec3) -> Option<PointClearance> {
        Some(PointClearance {
            distance: p.z,
            gradient: Vec3::z(),
        })
    }
    fn segment_clearance(&self, _: &Vec3, _: &Vec3) -> Option<SegmentClearance> {
        None
    }
}

/// A 2 × 2 × 2 lattice 3.2 m apart, its lower layer in the floor's collision band, each
/// robot moved by up to `jitter` m: λ7, λ8 and λ9 close together.
fn cube(rng: &mut rand::rngs::StdRng, jitter: f64) -> Vec<Vec3> {
    let mut positions = Vec::new();
    for z in [1.45, 4.65] {
        for y in [-1.6, 1.6] {
            for x in [-1.6, 1.6] {
                let d = Vec3::new(
                    rng.random_range(-jitter..jitter),
                    rng.random_range(-jitter..jitter),
                    rng.random_range(-jitter..jitter),
                );
                positions.push(Vec3::new(x, y, z) + d);
            }
        }
    }
    positions
}

fn levels(size: usize, positions: &[Vec3]) -> Vec<(f64, Vec3)> {
    let params = WeightParams::default();
    let clearances = Clearances::query(&params, positions, &Floor);
    let truth = TrueSpectrum::of(&params, positions, &clearances, true);
    cluster_levels(0.5, size, positions, &truth).expect("a rigid lattice")
}

#[test]
fn the_clusters_gradient_matches_finite_differences() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for size in [2, 3, 4] {
        let positions = cube(&mut rng, 0.15);
        let analytic = levels(size, &positions);
        let mu = analytic[0].0;
        assert!(
            analytic.iter().all(|(level, _)| *level == mu),
            "one level for all"
        );
        let h = 1e-6;
        for (i, (_, gradient)) in analytic.iter().enumerate() {
            for axis in 0..3 {
                let shifted = |step: f64| {
                    let mut p = positions.clone();
                    p[i][axis] += step;
                    levels(size, &p)[0].0
                };
                let numeric = (shifted(h) - shifted(-h)) / (2.0 * h);
                assert!(
                    (gradient[axis] - numeric).abs() <= 1e-5 * (1.0 + numeric.abs()),
                    "size {size}, robot {i}, axis {axis}: analytic {} numeric {numeric}",
                    gradient[axis]
                );
            }
        }
    }
}

/// The 8-robot lattice of a generated dive (`lattice-8-lamps-dive-s1`, t = 12.3 s,
/// team steering, the oracle), pressed to the floor: λ7, λ8 and λ9 within 0.25.
fn pressed_lattice() -> Vec<Vec3> {
    vec![
        Vec3::new(-1.7192, -1.5230, 1.4621),
        Vec3::new(1.7001, -1.6494, 1.4750),
        Vec3::new(-1.6203, 1.6524, 1.4782),
        Vec3::new(1.5498, 1.5589, 1.4688),
        Vec3::new(-1.6499, -1.6956, 3.9255),
        Vec3::new(1.7712, -1.7521, 3.8131),
        Vec3::new(-1.7054, 1.6099, 3.8416),
        Vec3::new(1.5953, 1.8670, 3.9038),
    ]
}

/// Robot 3 of the pressed lattice raised through ±5 cm: with two eigenvalues its
/// gradient bends sharply where λ9 overtakes λ8 (the dive's limit cycle sat on that
/// bend); with three the bend is gone. Measured as the largest change of slope of the
/// gradient's vertical component between neighbouring 1 mm steps.
#[test]
fn a_third_eigenvalue_takes_the_bend_out_of_the_gradient() {
    let positions = pressed_lattice();
    let params = WeightParams::default();
    let clearances = Clearances::query(&params, &positions, &Floor);
    let pairs = pair_weights_from(&params, &positions, &clearances, false);
    let spectrum = weighted_framework(positions.clone(), &pairs)
        .unwrap()
        .spectrum();
    let cluster = &spectrum.eigenvalues()[6..10];
    assert!(
        cluster[2] - cluster[0] < 0.25 && cluster[3] - cluster[0] > 0.5,
        "{cluster:?}"
    );
    let bend = |size: usize| {
        let g: Vec<f64> = (0..=100)
            .map(|s| {
                let mut p = positions.clone();
                p[3].z += -0.05 + 1e-3 * s as f64;
                levels(size, &p)[3].1.z
            })
            .collect();
        g.windows(3)
            .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs() / 1e-6)
            .fold(0.0, f64::max)
    };
    let (two, three) = (bend(2), bend(3));
    eprintln!(
        "largest second derivative of the vertical gradient: two {two:.0}, three {three:.0} 1/m^2"
    );
    assert!(three < 0.5 * two, "two {two}, three {three}");
}
