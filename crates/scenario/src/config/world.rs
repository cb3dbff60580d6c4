use super::*;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Agents {
    /// Initial positions, metres, one per robot (or generated from `layout`).
    #[serde(default)]
    pub positions: Vec<Point>,
    /// A team described instead of listed ([`crate::layout`]); the loader writes the
    /// positions it gives into `positions`, and the resolved config keeps only those.
    #[serde(default, skip_serializing)]
    pub layout: Option<Layout>,
    /// The special agent `i_c`: measures range and bearing, origin of the common frame.
    #[serde(default)]
    pub special: usize,
    /// Standard deviation of each agent's initial guess of its position relative to the
    /// special agent, metres (Prop. IV.2: convergence is local).
    #[serde(default = "default_initial_guess_noise")]
    pub initial_guess_noise: f64,
}

pub(super) fn default_initial_guess_noise() -> f64 {
    0.2
}

/// The shape of a generated team.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LayoutKind {
    /// The most nearly cubic `a × b × c` grid (at least two layers) that holds `n`,
    /// filled layer by layer.
    Lattice,
    /// Uniform in a cube of side `spacing·n^(1/3)`, no two closer than `0.8·spacing`.
    Random,
    /// The regular octahedron of edge `spacing`, a face down (n = 6).
    Octahedron,
}

impl LayoutKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Lattice => "lattice",
            Self::Random => "random",
            Self::Octahedron => "octahedron",
        }
    }
}

/// `[agents] layout = { kind, n, spacing, jitter, seed, center }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    pub kind: LayoutKind,
    pub n: usize,
    /// Grid step, edge or typical neighbour distance, metres.
    pub spacing: f64,
    /// Standard deviation of the Gaussian jitter added to every coordinate, metres.
    #[serde(default)]
    pub jitter: f64,
    /// Seed of the jitter and of `random` placement.
    #[serde(default = "default_layout_seed")]
    pub seed: u64,
    /// Centre of the team, metres.
    #[serde(default = "default_layout_center")]
    pub center: Point,
}

pub(super) fn default_layout_seed() -> u64 {
    1
}

pub(super) fn default_layout_center() -> Point {
    [0.0, 0.0, 3.5]
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// Lower corner of the flight volume, metres; leaving it counts as a collision.
    pub bounds_min: Point,
    /// Upper corner of the flight volume, metres.
    pub bounds_max: Point,
    /// Height of the floor, metres (a robot below `floor + robot_radius` has collided).
    pub floor: f64,
    /// Robot radius, metres: two robots closer than twice this have collided.
    pub robot_radius: f64,
    /// Width δ (m) of the smooth minimum over the obstacles (and the floor) that gives a
    /// robot's or a line of sight's clearance: `−δ ln Σ_k e^{−d_k/δ}`, at most `δ ln k`
    /// below the nearest distance, with a gradient that blends between features instead
    /// of jumping where the nearest one changes. 0: the plain nearest distance.
    pub clearance_blend: f64,
    pub boxes: Vec<BoxObstacle>,
    pub cylinders: Vec<CylinderObstacle>,
    pub spheres: Vec<SphereObstacle>,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            bounds_min: [-50.0, -50.0, 0.0],
            bounds_max: [50.0, 50.0, 20.0],
            floor: 0.0,
            robot_radius: 0.25,
            clearance_blend: 0.1,
            boxes: Vec::new(),
            cylinders: Vec::new(),
            spheres: Vec::new(),
        }
    }
}

/// An axis-aligned box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxObstacle {
    pub center: Point,
    pub half_extents: Point,
}

/// A vertical cylinder (a pillar) from `z_min` to `z_max`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderObstacle {
    pub center: [f64; 2],
    pub radius: f64,
    pub z_min: f64,
    pub z_max: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereObstacle {
    pub center: Point,
    pub radius: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensing {
    /// Standard deviation of range noise, metres (one draw per pair and tick, shared by
    /// both ends, as two-way ranging gives).
    pub range_noise: f64,
    /// Standard deviation of the special agent's bearing noise, radians.
    pub bearing_noise: f64,
    /// Probability that a sensed link's measurement is missing at a tick (both ends miss
    /// it together: the two-way ranging exchange failed). Not a topology change: no event.
    pub dropout: f64,
    /// Range outliers: with probability `rate` per sensed link and tick, `size` metres
    /// are added to the range (both ends, and the special agent's relative position).
    pub outliers: Outliers,
    /// Seconds between a measurement and its delivery to the agents (rounded to whole
    /// agent ticks); the operators' inputs are not delayed.
    pub latency: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Outliers {
    pub rate: f64,
    pub size: f64,
}

impl Default for Sensing {
    fn default() -> Self {
        Self {
            range_noise: 0.0,
            bearing_noise: 0.0,
            dropout: 0.0,
            outliers: Outliers::default(),
            latency: 0.0,
        }
    }
}
