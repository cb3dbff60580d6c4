//! Teams from a description: `[agents] layout = { kind, n, spacing, jitter, seed, center }`
//! instead of a list of positions. The start checks (infinitesimal rigidity, λ7 > λmin,
//! clearance from obstacles) then judge the generated positions like listed ones.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::{ConfigError, Layout, LayoutKind, Point};

/// Tries to place each robot of a `random` layout before giving up.
const RANDOM_TRIES: usize = 10_000;
/// Closest two robots of a `random` layout, as a share of `spacing`.
const RANDOM_MIN_SHARE: f64 = 0.8;

/// The positions `layout` describes, or why it describes none.
pub fn generate(layout: &Layout) -> Result<Vec<Point>, ConfigError> {
    let key = |field: &str| format!("agents.layout.{field}");
    let n = layout.n;
    if !(3..=messages::MAX_TEAM).contains(&n) {
        return Err(ConfigError::invalid(
            key("n"),
            n,
            format!(
                "must be in 3..={} (lambda7 needs three robots; the wire carries at most {})",
                messages::MAX_TEAM,
                messages::MAX_TEAM
            ),
        ));
    }
    if layout.spacing <= 0.0 {
        return Err(ConfigError::invalid(
            key("spacing"),
            layout.spacing,
            "must be > 0 m",
        ));
    }
    if !(0.0..0.25 * layout.spacing).contains(&layout.jitter) {
        return Err(ConfigError::invalid(
            key("jitter"),
            layout.jitter,
            format!(
                "must be in [0, spacing/4 = {}) m: more would let robots collide",
                0.25 * layout.spacing
            ),
        ));
    }
    let mut rng = StdRng::seed_from_u64(layout.seed);
    let centred: Vec<[f64; 3]> = match layout.kind {
        LayoutKind::Lattice => lattice(n, layout.spacing),
        LayoutKind::Octahedron => {
            if n != 6 {
                return Err(ConfigError::invalid(
                    key("n"),
                    n,
                    "an octahedron has 6 robots",
                ));
            }
            octahedron(layout.spacing)
        }
        LayoutKind::Random => random(n, layout.spacing, &mut rng).ok_or_else(|| {
            ConfigError::invalid(
                key("kind"),
                "\"random\"",
                format!(
                    "could not place {n} robots {} m apart in {RANDOM_TRIES} tries each",
                    RANDOM_MIN_SHARE * layout.spacing
                ),
            )
        })?,
    };
    let noise = Normal::new(0.0, layout.jitter).expect("jitter checked finite and >= 0");
    Ok(centred
        .into_iter()
        .map(|p| {
            let mut q = [0.0; 3];
            for k in 0..3 {
                q[k] = layout.center[k] + p[k] + noise.sample(&mut rng);
            }
            q
        })
        .collect())
}

/// Grid dimensions `a ≥ b ≥ c ≥ 2` with `a·b·c ≥ n`: the fewest empty places first, then
/// the most nearly cubic (two layers at least: a flat team is not rigid in 3-D).
fn lattice_dims(n: usize) -> (usize, usize, usize) {
    let mut best = (n, n, n);
    let score = |(a, b, c): (usize, usize, usize)| (a * b * c - n, a - c);
    for c in 2..=n {
        for b in c..=n {
            let a = n.div_ceil(b * c).max(b);
            if a * b * c >= n && score((a, b, c)) < score(best) {
                best = (a, b, c);
            }
            if b * c > n {
                break;
            }
        }
        if c * c > n {
            break;
        }
    }
    best
}

fn lattice(n: usize, spacing: f64) -> Vec<[f64; 3]> {
    let (a, b, c) = lattice_dims(n);
    let offset = |i: usize, len: usize| (i as f64 - (len - 1) as f64 / 2.0) * spacing;
    let mut points = Vec::with_capacity(n);
    'fill: for k in 0..c {
        for j in 0..b {
            for i in 0..a {
                if points.len() == n {
                    break 'fill;
                }
                points.push([offset(i, a), offset(j, b), offset(k, c)]);
            }
        }
    }
    points
}

/// A face down: the bottom triangle at angles 0°, 120°, 240°, the top one turned by 60°,
/// circumradius `a/√3`, the faces `a·√(2/3)` apart.
fn octahedron(edge: f64) -> Vec<[f64; 3]> {
    let radius = edge / 3.0_f64.sqrt();
    let half_height = 0.5 * edge * (2.0_f64 / 3.0).sqrt();
    (0..6)
        .map(|k| {
            let angle = (k as f64) * std::f64::consts::FRAC_PI_3;
            let z = if k % 2 == 0 {
                -half_height
            } else {
                half_height
            };
            [radius * angle.cos(), radius * angle.sin(), z]
        })
        .collect()
}

fn random(n: usize, spacing: f64, rng: &mut StdRng) -> Option<Vec<[f64; 3]>> {
    let side = spacing * (n as f64).cbrt();
    let min_distance = RANDOM_MIN_SHARE * spacing;
    let mut points: Vec<[f64; 3]> = Vec::with_capacity(n);
    for _ in 0..n {
        let placed = (0..RANDOM_TRIES).find_map(|_| {
            let p: [f64; 3] = std::array::from_fn(|_| rng.random_range(-0.5..0.5) * side);
            points
                .iter()
                .all(|q| {
                    let d2: f64 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                    d2 >= min_distance * min_distance
                })
                .then_some(p)
        })?;
        points.push(placed);
    }
    Some(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
        (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
    }

    #[test]
    fn lattice_dimensions_are_the_tightest_near_cube_of_two_layers_or_more() {
        assert_eq!(lattice_dims(12), (3, 2, 2));
        assert_eq!(lattice_dims(24), (4, 3, 2));
        assert_eq!(lattice_dims(48), (4, 4, 3));
        assert_eq!(lattice_dims(8), (2, 2, 2));
        assert_eq!(lattice_dims(27), (3, 3, 3));
        assert_eq!(lattice_dims(6), (2, 2, 2));
    }

    #[test]
    fn the_octahedron_has_twelve_edges_of_its_length_and_three_diagonals() {
        let p = octahedron(4.0);
        let mut lengths: Vec<f64> = (0..6)
            .flat_map(|i| (i + 1..6).map(move |j| (i, j)))
            .map(|(i, j)| distance(&p[i], &p[j]))
            .collect();
        lengths.sort_by(f64::total_cmp);
        for l in &lengths[..12] {
            assert!((l - 4.0).abs() < 1e-12, "{lengths:?}");
        }
        for l in &lengths[12..] {
            assert!((l - 4.0 * 2.0_f64.sqrt()).abs() < 1e-12, "{lengths:?}");
        }
    }

    #[test]
    fn random_layouts_keep_their_distance_and_repeat_with_their_seed() {
        let layout = Layout {
            kind: LayoutKind::Random,
            n: 24,
            spacing: 3.0,
            jitter: 0.0,
            seed: 7,
            center: [0.0, 0.0, 4.0],
        };
        let p = generate(&layout).unwrap();
        assert_eq!(p.len(), 24);
        for i in 0..24 {
            for j in i + 1..24 {
                assert!(distance(&p[i], &p[j]) >= 2.4 - 1e-12);
            }
        }
        assert_eq!(p, generate(&layout).unwrap());
        assert_ne!(p, generate(&Layout { seed: 8, ..layout }).unwrap());
    }
}
