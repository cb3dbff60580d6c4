//! Helpers shared by the rigidity crate's integration tests.
#![allow(dead_code)]

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rigidity::Vec3;
use rigidity::weights::{Obstacles, PointClearance, SegmentClearance};

pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

pub fn random_positions(rng: &mut StdRng, n: usize, half_width: f64) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.random_range(-half_width..half_width),
                rng.random_range(-half_width..half_width),
                rng.random_range(-half_width..half_width),
            )
        })
        .collect()
}

/// A spherical obstacle with closed-form clearances, independent of parry3d, so the
/// weight gradients can be checked against finite differences of exact distances.
pub struct Sphere {
    pub centre: Vec3,
    pub radius: f64,
}

impl Obstacles for Sphere {
    fn point_clearance(&self, point: &Vec3) -> Option<PointClearance> {
        let d = point - self.centre;
        Some(PointClearance {
            distance: d.norm() - self.radius,
            gradient: d.normalize(),
        })
    }

    fn segment_clearance(&self, a: &Vec3, b: &Vec3) -> Option<SegmentClearance> {
        let ab = b - a;
        let t = ((self.centre - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        let closest = a + t * ab;
        let unit = (closest - self.centre).normalize();
        Some(SegmentClearance {
            distance: (closest - self.centre).norm() - self.radius,
            gradient_a: (1.0 - t) * unit,
            gradient_b: t * unit,
        })
    }
}

/// Central difference of a scalar function of all positions, w.r.t. every coordinate.
pub fn numeric_gradient(positions: &[Vec3], h: f64, f: impl Fn(&[Vec3]) -> f64) -> Vec<Vec3> {
    let mut p = positions.to_vec();
    let mut g = vec![Vec3::zeros(); p.len()];
    for i in 0..p.len() {
        for axis in 0..3 {
            let x0 = p[i][axis];
            p[i][axis] = x0 + h;
            let plus = f(&p);
            p[i][axis] = x0 - h;
            let minus = f(&p);
            p[i][axis] = x0;
            g[i][axis] = (plus - minus) / (2.0 * h);
        }
    }
    g
}

/// Largest component-wise difference, relative to the largest component of `expected`.
pub fn relative_max_error(actual: &[Vec3], expected: &[Vec3]) -> f64 {
    let scale = expected
        .iter()
        .map(|v| v.amax())
        .fold(0.0_f64, f64::max)
        .max(1e-12);
    actual
        .iter()
        .zip(expected)
        .map(|(a, e)| (a - e).amax())
        .fold(0.0, f64::max)
        / scale
}
