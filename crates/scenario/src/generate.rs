//! Scenario families for testing a law beyond the scenarios it was tuned on: a team
//! ([`Family`], 6–48 robots), a room ([`Room`]) and what the two operators do ([`Motion`]),
//! seeded. Every generated scenario uses the project's defaults — derived gains, derived
//! barrier levels — and sets only what the family needs: the positions, the obstacles,
//! `potential.lambda_min` (0.4 of the start's λ7, the user's one choice) and the
//! operators' velocity segments, at their `max_speed` for the whole run (the hard case).
//!
//! [`generate`] checks its own output with the loader: a scenario it writes that the
//! loader refuses is a bug of the generator, reported as an error, never written.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};
use serde::{Deserialize, Serialize};

use crate::{ConfigError, Layout, LayoutKind, Point, Scenario, layout};

/// The shape of the team.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// The most nearly cubic grid of 3.2 m, jittered by 0.15 m.
    Lattice,
    /// Uniform in a cube, no two robots closer than 2.4 m.
    Blob,
    /// Spread over a sphere (a Fibonacci spiral), neighbours ~3.2 m apart.
    Sphere,
    /// A closed tube around a vertical loop: sections of four robots (three where n is
    /// not a multiple of 4), each turned by half a step against the last (at n = 6 a
    /// triangular antiprism).
    Ring,
}

/// The obstacles the team meets on its way east.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Room {
    None,
    /// One pillar on the team's path, 5 m ahead of its front.
    Pillar,
    /// Pillars on a jittered 6 m grid from 4 m ahead of the team on.
    Forest,
    /// A wall across the path, 6 m ahead, with a gap 0.6 of the team's width (4 m at
    /// least).
    Wall,
    /// Small lamps hanging at the team's mid-height along its path.
    Lamps,
}

/// What the two operators do (operators A and B steer the two front robots, top and
/// bottom of the team's east face).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// Both east.
    East,
    /// Each towards the other's start, through each other.
    Swap,
    /// Apart, along the line between them, for the whole run.
    Split,
    /// A through the position of its nearest teammate and beyond; B holds.
    PushTeammate,
    /// A east into a pillar placed 4 m ahead of it; B holds.
    PushObstacle,
    /// Both east for half the run, then west.
    Reverse,
    /// Both around the team's vertical axis, the same way.
    Orbit,
    /// Both straight down towards the floor.
    Dive,
}

impl Family {
    pub const ALL: [Self; 4] = [Self::Lattice, Self::Blob, Self::Sphere, Self::Ring];
}
impl Room {
    pub const ALL: [Self; 5] = [
        Self::None,
        Self::Pillar,
        Self::Forest,
        Self::Wall,
        Self::Lamps,
    ];
}
impl Motion {
    pub const ALL: [Self; 8] = [
        Self::East,
        Self::Swap,
        Self::Split,
        Self::PushTeammate,
        Self::PushObstacle,
        Self::Reverse,
        Self::Orbit,
        Self::Dive,
    ];
}

macro_rules! named {
    ($ty:ty { $($variant:ident => $name:literal),* $(,)? }) => {
        impl $ty {
            pub fn as_str(self) -> &'static str {
                match self { $(Self::$variant => $name),* }
            }
        }
        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
        impl std::str::FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($name => Ok(Self::$variant),)*
                    other => Err(format!(
                        "{other:?}: expected one of {}",
                        [$($name),*].join(", ")
                    )),
                }
            }
        }
    };
}

named!(Family { Lattice => "lattice", Blob => "blob", Sphere => "sphere", Ring => "ring" });
named!(Room { None => "none", Pillar => "pillar", Forest => "forest", Wall => "wall", Lamps => "lamps" });
named!(Motion {
    East => "east", Swap => "swap", Split => "split", PushTeammate => "push_teammate",
    PushObstacle => "push_obstacle", Reverse => "reverse", Orbit => "orbit", Dive => "dive",
});

/// One scenario to generate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub family: Family,
    pub room: Room,
    pub motion: Motion,
    pub n: usize,
    pub seed: u64,
    /// Simulated seconds.
    pub duration: f64,
    /// The operators' speed, m/s: their `max_speed`, held for the whole run.
    pub operator_speed: f64,
}

impl Spec {
    /// `lattice-12-pillar-push_teammate-s3`: the file stem.
    pub fn name(&self) -> String {
        format!(
            "{}-{}-{}-{}-s{}",
            self.family, self.n, self.room, self.motion, self.seed
        )
    }
}

/// `potential.lambda_min` as a share of the start's λ7.
pub const LAMBDA_MIN_SHARE: f64 = 0.4;
/// The operators' speed of the suite, m/s.
pub const OPERATOR_SPEED: f64 = 0.3;
/// Tries of a family's random placement (the seed advanced each time) before the
/// generator gives up on a start that is not rigid enough.
const PLACEMENT_TRIES: u64 = 20;
/// Neighbour distance of every family, metres (within the 6 m sensing range with room).
const SPACING: f64 = 3.2;
/// Start jitter of every coordinate, metres.
const JITTER: f64 = 0.15;

/// The suite: every size × every motion, in `variants` rotations of team family and room
/// (each size meets every family and each motion every room), each over `seeds` seeds.
pub fn suite(sizes: &[usize], seeds: u64, variants: usize, duration: f64) -> Vec<Spec> {
    let mut specs = Vec::new();
    for (a, &n) in sizes.iter().enumerate() {
        for (b, &motion) in Motion::ALL.iter().enumerate() {
            for v in 0..variants {
                let family = Family::ALL[(a + b + 2 * v) % Family::ALL.len()];
                let room = Room::ALL[(2 * a + b + 3 * v) % Room::ALL.len()];
                for seed in 1..=seeds {
                    specs.push(Spec {
                        family,
                        room,
                        motion,
                        n,
                        seed,
                        duration,
                        operator_speed: OPERATOR_SPEED,
                    });
                }
            }
        }
    }
    specs
}

/// A generated scenario: its name and its TOML text (which the loader accepts).
#[derive(Debug, Clone)]
pub struct Generated {
    pub name: String,
    pub toml: String,
    pub scenario: Scenario,
}

/// Writes the scenario `spec` describes, checked by the loader.
pub fn generate(spec: &Spec) -> Result<Generated, ConfigError> {
    let mut last_error = None;
    for attempt in 0..PLACEMENT_TRIES {
        let positions = team(spec, spec.seed.wrapping_mul(1000).wrapping_add(attempt))?;
        let toml = match compose(spec, &positions) {
            Ok(text) => text,
            Err(e) => {
                last_error = Some(e);
                continue;
            }
        };
        match Scenario::from_toml_str(&toml, &spec.name(), &[]) {
            Ok(scenario) => {
                return Ok(Generated {
                    name: spec.name(),
                    toml,
                    scenario,
                });
            }
            Err(e) => last_error = Some(e),
        }
    }
    Err(last_error.expect("at least one try"))
}

fn team(spec: &Spec, seed: u64) -> Result<Vec<Point>, ConfigError> {
    let n = spec.n;
    let mut rng = StdRng::seed_from_u64(seed);
    let base: Vec<Point> = match spec.family {
        Family::Lattice | Family::Blob => {
            let kind = if spec.family == Family::Lattice {
                LayoutKind::Lattice
            } else {
                LayoutKind::Random
            };
            let spacing = if kind == LayoutKind::Random {
                3.0
            } else {
                SPACING
            };
            return layout::generate(&Layout {
                kind,
                n,
                spacing,
                jitter: JITTER,
                seed,
                center: [0.0, 0.0, 0.0],
            })
            .map(lift);
        }
        Family::Sphere => {
            // A Fibonacci spiral: n points evenly over the sphere whose area per robot is
            // that of a triangular lattice of the spacing.
            let radius =
                (SPACING * (n as f64 * 3f64.sqrt() / (8.0 * std::f64::consts::PI)).sqrt()).max(2.6);
            let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
            (0..n)
                .map(|k| {
                    let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
                    let r = (1.0 - z * z).sqrt();
                    let angle = golden * k as f64;
                    [
                        radius * r * angle.cos(),
                        radius * r * angle.sin(),
                        radius * z,
                    ]
                })
                .collect()
        }
        Family::Ring => {
            // A closed tube: sections of q robots (a square, or a triangle where n is not a
            // multiple of 4) around a vertical loop, each section turned by half a step
            // against the last, so that the tube's surface is triangulated and closed.
            // Two sections (a prism-like antiprism) or four and more: three sections of
            // squares would leave the tube's far sides out of range.
            let fits = |q: usize| n.is_multiple_of(q) && (n / q == 2 || n / q >= 4);
            let Some(q) = [4, 3].into_iter().find(|&q| fits(q)) else {
                return Err(ConfigError::invalid(
                    "agents.positions",
                    "ring",
                    format!("a ring needs 2 or 4+ sections of 3 or 4 robots, not {n} robots"),
                ));
            };
            let sections = n / q;
            let side = 2.8;
            let rho = side / (2.0 * (std::f64::consts::PI / q as f64).sin());
            let radius = if sections == 2 {
                1.5
            } else {
                (3.0 / (2.0 * (std::f64::consts::PI / sections as f64).sin())).max(rho + 1.6)
            };
            (0..n)
                .map(|k| {
                    let (section, j) = (k / q, k % q);
                    let phi = std::f64::consts::TAU * section as f64 / sections as f64;
                    let theta =
                        std::f64::consts::TAU * (j as f64 + 0.5 * section as f64) / q as f64;
                    if sections == 2 {
                        // Two sections face each other across the loop's axis.
                        let x = if section == 0 { -radius } else { radius };
                        return [x, rho * theta.cos(), rho * theta.sin()];
                    }
                    let r = radius + rho * theta.cos();
                    [r * phi.cos(), r * phi.sin(), rho * theta.sin()]
                })
                .collect()
        }
    };
    let noise = rand_distr::Normal::new(0.0, JITTER).expect("finite jitter");
    Ok(lift(
        base.into_iter()
            .map(|p| p.map(|x| x + rand_distr::Distribution::sample(&noise, &mut rng)))
            .collect(),
    ))
}

/// Rests the team's lowest robot 2 m above the floor, its centroid at x = y = 0.
fn lift(mut points: Vec<Point>) -> Vec<Point> {
    let n = points.len() as f64;
    let cx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let cy = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let low = points.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    for p in &mut points {
        p[0] = round(p[0] - cx);
        p[1] = round(p[1] - cy);
        p[2] = round(p[2] - low + 2.0);
    }
    points
}

fn round(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The team's axis-aligned box: (min, max).
fn extent(points: &[Point]) -> (Point, Point) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

fn distance(a: &Point, b: &Point) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// The start's λ7 with the scenario's default weights and no obstacles (the generator
/// keeps every obstacle clear of the start's links).
fn start_lambda7(positions: &[Point]) -> Option<f64> {
    let params = rigidity::weights::WeightParams::default();
    let points: Vec<rigidity::Vec3> = positions
        .iter()
        .map(|p| rigidity::Vec3::new(p[0], p[1], p[2]))
        .collect();
    let pairs = pair_weights(&params, &points, &NoObstacles);
    let spectrum = weighted_framework(points, &pairs).ok()?.spectrum();
    spectrum
        .is_infinitesimally_rigid()
        .then(|| spectrum.lambda7())
}

struct Obstacles {
    cylinders: Vec<([f64; 2], f64)>,
    boxes: Vec<(Point, Point)>,
}

fn compose(spec: &Spec, positions: &[Point]) -> Result<String, ConfigError> {
    let lambda7 = start_lambda7(positions).ok_or_else(|| {
        ConfigError::invalid(
            "agents.positions",
            spec.family,
            "the generated start is not rigid",
        )
    })?;
    let n = positions.len();
    let (lo, hi) = extent(positions);
    let centre: Point =
        std::array::from_fn(|k| positions.iter().map(|p| p[k]).sum::<f64>() / n as f64);
    // The operators: the two front robots, the upper and the lower of the east face; the
    // special agent: the robot nearest the centre that no operator steers.
    let by = |score: &dyn Fn(&Point) -> f64, skip: &[usize]| {
        (0..n)
            .filter(|i| !skip.contains(i))
            .max_by(|&i, &j| score(&positions[i]).total_cmp(&score(&positions[j])))
            .expect("n >= 3")
    };
    let a = by(&|p| p[0] + 0.5 * p[2], &[]);
    let b = by(&|p| p[0] - 0.5 * p[2], &[a]);
    let special = by(&|p| -distance(p, &centre), &[a, b]);
    let (pa, pb) = (positions[a], positions[b]);
    let v = spec.operator_speed;
    let t_end = spec.duration;

    let mut rng = StdRng::seed_from_u64(spec.seed ^ 0x005e_ed0f_0b57);
    let mut obstacles = room(spec.room, &lo, &hi, &centre, &mut rng);
    let segments: [Vec<[f64; 5]>; 2] = match spec.motion {
        Motion::East => [east(v, t_end), east(v, t_end)],
        Motion::Swap => {
            let d = unit(&sub(&pb, &pa));
            let t = distance(&pa, &pb) / v;
            [
                vec![seg(0.0, t.min(t_end), scale(&d, v))],
                vec![seg(0.0, t.min(t_end), scale(&d, -v))],
            ]
        }
        Motion::Split => {
            let d = unit(&sub(&pa, &pb));
            [
                vec![seg(0.0, t_end, scale(&d, v))],
                vec![seg(0.0, t_end, scale(&d, -v))],
            ]
        }
        Motion::PushTeammate => {
            let target = by(&|p| -distance(p, &pa), &[a]);
            let d = unit(&sub(&positions[target], &pa));
            [vec![seg(0.0, t_end, scale(&d, v))], Vec::new()]
        }
        Motion::PushObstacle => {
            obstacles.cylinders.push(([pa[0] + 4.0, pa[1]], 0.4));
            [east(v, t_end), Vec::new()]
        }
        Motion::Reverse => {
            let half = 0.5 * t_end;
            let there_and_back = vec![
                seg(0.0, half, [v, 0.0, 0.0]),
                seg(half, t_end, [-v, 0.0, 0.0]),
            ];
            [there_and_back.clone(), there_and_back]
        }
        Motion::Orbit => [orbit(&pa, &centre, v, t_end), orbit(&pb, &centre, v, t_end)],
        Motion::Dive => [
            vec![seg(0.0, t_end, [0.0, 0.0, -v])],
            vec![seg(0.0, t_end, [0.0, 0.0, -v])],
        ],
    };

    let lambda_min = significant(LAMBDA_MIN_SHARE * lambda7);
    let mut out = String::new();
    let w = &mut out;
    use std::fmt::Write as _;
    let _ = writeln!(
        w,
        "# Generated by `swarm generate`: team {} of {n}, room {}, operators {}, seed {}.\n\
         # Derived gains and barrier levels; lambda_min = {LAMBDA_MIN_SHARE} of the start's \
         lambda7 ({lambda7:.4}).\n\
         # Operators: A = robot {a}, B = robot {b}, at {v} m/s for the whole run.\n",
        spec.family, spec.room, spec.motion, spec.seed
    );
    let _ = writeln!(w, "name = {:?}", spec.name());
    let _ = writeln!(w, "seed = {}", spec.seed);
    let _ = writeln!(w, "duration = {}\n", spec.duration);
    let _ = writeln!(w, "[agents]\nspecial = {special}\npositions = [");
    for p in positions {
        let _ = writeln!(w, "  [{}, {}, {}],", p[0], p[1], p[2]);
    }
    let _ = writeln!(w, "]\n");
    // The world box (a simulation bound the agents do not sense) leaves room for the
    // operators' whole travel, `v·t_end`, on every side and above: at 1 m/s a split or a
    // climb reached the 30 m margin and the 6 m ceiling.
    let travel = v * t_end;
    let margin = 30.0 + travel;
    let ceiling = (hi[2] + 6.0 + travel).ceil();
    let _ = writeln!(
        w,
        "[world]\nbounds_min = [{}, {}, 0.0]\nbounds_max = [{}, {}, {}]\n",
        (lo[0] - margin).floor(),
        (lo[1] - margin).floor(),
        (hi[0] + 20.0 + margin).ceil(),
        (hi[1] + margin).ceil(),
        ceiling
    );
    for (c, r) in &obstacles.cylinders {
        let _ = writeln!(
            w,
            "[[world.cylinders]]\ncenter = [{}, {}]\nradius = {r}\nz_min = 0.0\nz_max = {ceiling}\n",
            round(c[0]),
            round(c[1])
        );
    }
    for (c, h) in &obstacles.boxes {
        let _ = writeln!(
            w,
            "[[world.boxes]]\ncenter = [{}, {}, {}]\nhalf_extents = [{}, {}, {}]\n",
            round(c[0]),
            round(c[1]),
            round(c[2]),
            h[0],
            h[1],
            h[2]
        );
    }
    let _ = writeln!(w, "[potential]\nlambda_min = {lambda_min}\n");
    let _ = writeln!(
        w,
        "[rates]\nagent_hz = 1000.0\nphysics_hz = 1000.0\nlog_hz = 50.0\n"
    );
    for (agent, segs) in [(a, &segments[0]), (b, &segments[1])] {
        let _ = writeln!(
            w,
            "[[operators]]\nagent = {agent}\nmax_speed = {v}\nsegments = ["
        );
        for s in segs {
            let _ = writeln!(
                w,
                "  [{}, {}, {}, {}, {}],",
                round(s[0]),
                round(s[1]),
                round(s[2]),
                round(s[3]),
                round(s[4])
            );
        }
        let _ = writeln!(w, "]\n");
    }
    Ok(out)
}

fn room(room: Room, lo: &Point, hi: &Point, centre: &Point, rng: &mut StdRng) -> Obstacles {
    let mut o = Obstacles {
        cylinders: Vec::new(),
        boxes: Vec::new(),
    };
    let front = hi[0];
    match room {
        Room::None => {}
        Room::Pillar => o.cylinders.push(([front + 5.0, centre[1]], 0.4)),
        Room::Forest => {
            let mut x = front + 4.0;
            while x < front + 40.0 {
                let mut y = lo[1] - 6.0;
                while y <= hi[1] + 6.0 {
                    let jx = rng.random_range(-1.5..1.5);
                    let jy = rng.random_range(-1.5..1.5);
                    o.cylinders.push(([x + jx, y + jy], 0.3));
                    y += 6.0;
                }
                x += 6.0;
            }
        }
        Room::Wall => {
            let width = (hi[1] - lo[1]).max(1.0);
            let gap = (0.6 * width).max(4.0);
            let x = front + 6.0;
            let (ymin, ymax) = (lo[1] - 30.0, hi[1] + 30.0);
            let z = 0.5 * (hi[2] + 6.0);
            let left_hi = centre[1] - 0.5 * gap;
            let right_lo = centre[1] + 0.5 * gap;
            o.boxes.push((
                [x, 0.5 * (ymin + left_hi), z],
                [0.15, round(0.5 * (left_hi - ymin)), round(z)],
            ));
            o.boxes.push((
                [x, 0.5 * (right_lo + ymax), z],
                [0.15, round(0.5 * (ymax - right_lo)), round(z)],
            ));
        }
        Room::Lamps => {
            for k in 0..6 {
                let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                o.boxes.push((
                    [front + 3.0 + 4.0 * k as f64, centre[1] + side, centre[2]],
                    [0.1, 0.1, 0.1],
                ));
            }
        }
    }
    o
}

fn east(v: f64, t_end: f64) -> Vec<[f64; 5]> {
    vec![seg(0.0, t_end, [v, 0.0, 0.0])]
}

/// Around the vertical axis through `centre`, counter-clockwise, one segment a second.
fn orbit(p: &Point, centre: &Point, v: f64, t_end: f64) -> Vec<[f64; 5]> {
    let (rx, ry) = (p[0] - centre[0], p[1] - centre[1]);
    let radius = rx.hypot(ry).max(1.0);
    let start = ry.atan2(rx);
    let omega = v / radius;
    let mut out = Vec::new();
    let mut t = 0.0;
    while t < t_end {
        let angle = start + omega * (t + 0.5);
        let end = (t + 1.0).min(t_end);
        out.push(seg(t, end, [-v * angle.sin(), v * angle.cos(), 0.0]));
        t = end;
    }
    out
}

fn seg(t0: f64, t1: f64, v: Point) -> [f64; 5] {
    [t0, t1, v[0], v[1], v[2]]
}
fn sub(a: &Point, b: &Point) -> Point {
    std::array::from_fn(|k| a[k] - b[k])
}
fn scale(a: &Point, s: f64) -> Point {
    a.map(|x| x * s)
}
fn unit(a: &Point) -> Point {
    let norm = distance(a, &[0.0; 3]).max(1e-9);
    scale(a, 1.0 / norm)
}

/// Three significant digits.
fn significant(x: f64) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let digits = 2 - x.abs().log10().floor() as i32;
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

#[cfg(test)]
mod tests {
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
}
