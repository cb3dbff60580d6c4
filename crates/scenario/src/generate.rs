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
use std::fmt::Write as _;

use crate::{ConfigError, Layout, LayoutKind, Point, Scenario, layout};

mod compose;
use compose::*;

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

#[cfg(test)]
mod tests;
