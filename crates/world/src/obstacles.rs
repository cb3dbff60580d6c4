use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, Segment, Shape};
use rigidity::Vec3;
use rigidity::weights::{Obstacles, PointClearance, SegmentClearance};
use scenario::WorldConfig;

struct Obstacle {
    /// Its config path, e.g. `world.cylinders[2]`.
    name: String,
    pose: Isometry3<f64>,
    shape: Box<dyn Shape>,
    aabb: Aabb,
}

/// The static obstacles of a world (boxes, vertical cylinders, spheres), answering the
/// clearance queries of the weights with parry3d. Obstacles farther than `reach` from a
/// query are skipped by an AABB test; when none is within reach the answer is `None`
/// (clearance factor 1), which is exact as long as `reach ≥ ℓ_safe`.
pub struct ObstacleMap {
    obstacles: Vec<Obstacle>,
    /// Height of the floor: a robot's clearance counts it (so the weights keep robots off
    /// it), a link's line of sight does not (the floor occludes nothing above it).
    floor: f64,
    reach: f64,
    /// δ of the smooth minimum over features; 0 for the nearest one.
    blend: f64,
}

/// Features farther than this many δ beyond `reach` weigh less than e⁻⁸ in the smooth
/// minimum: leaving them out changes the clearance by less than δ·e⁻⁸.
const BLEND_REACH: f64 = 8.0;

/// `−δ ln Σ_k e^{−d_k/δ}` over `(distance, gradients…)` features and the matching blend
/// of their gradients (softmax weights); the nearest feature alone when `blend` is 0.
fn smooth_min<const G: usize>(
    features: &[(f64, [Vec3; G])],
    blend: f64,
) -> Option<(f64, [Vec3; G])> {
    let nearest = features.iter().map(|f| f.0).min_by(f64::total_cmp)?;
    if blend <= 0.0 {
        return features.iter().find(|f| f.0 == nearest).copied();
    }
    let mut total = 0.0;
    let mut gradient = [Vec3::zeros(); G];
    for (distance, gradients) in features {
        let weight = (-(distance - nearest) / blend).exp();
        total += weight;
        for (g, f) in gradient.iter_mut().zip(gradients) {
            *g += weight * f;
        }
    }
    for g in &mut gradient {
        *g /= total;
    }
    Some(((nearest - blend * total.ln()).max(0.0), gradient))
}

impl ObstacleMap {
    /// `reach` ≥ `ℓ_safe` makes the clearances exact where the weights use them; the smooth
    /// minimum of `config.clearance_blend` widens it by [`BLEND_REACH`]·δ.
    pub fn new(config: &WorldConfig, reach: f64) -> Self {
        let mut obstacles = Vec::new();
        let mut push = |name: String, pose: Isometry3<f64>, shape: Box<dyn Shape>| {
            let aabb = shape.compute_aabb(&pose);
            obstacles.push(Obstacle {
                name,
                pose,
                shape,
                aabb,
            });
        };
        for (k, b) in config.boxes.iter().enumerate() {
            push(
                format!("world.boxes[{k}]"),
                Isometry3::translation(b.center[0], b.center[1], b.center[2]),
                Box::new(Cuboid::new(Vector3::from(b.half_extents))),
            );
        }
        for (k, c) in config.cylinders.iter().enumerate() {
            // parry's cylinder axis is y; turn it to z.
            let rotation =
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
            let centre = Translation3::new(c.center[0], c.center[1], 0.5 * (c.z_min + c.z_max));
            push(
                format!("world.cylinders[{k}]"),
                Isometry3::from_parts(centre, rotation),
                Box::new(Cylinder::new(0.5 * (c.z_max - c.z_min), c.radius)),
            );
        }
        for (k, s) in config.spheres.iter().enumerate() {
            push(
                format!("world.spheres[{k}]"),
                Isometry3::translation(s.center[0], s.center[1], s.center[2]),
                Box::new(Ball::new(s.radius)),
            );
        }
        Self {
            obstacles,
            floor: config.floor,
            reach: reach + BLEND_REACH * config.clearance_blend,
            blend: config.clearance_blend,
        }
    }

    /// The floor (when within reach) and every obstacle near `point`: distance and the
    /// gradient of the distance.
    fn point_features(&self, point: &Vec3) -> Vec<(f64, [Vec3; 1])> {
        let pt = Point3::from(*point);
        let height = point.z - self.floor;
        let mut features: Vec<(f64, [Vec3; 1])> = Vec::new();
        if height <= self.reach {
            features.push((height.max(0.0), [Vec3::z()]));
        }
        for o in self.near(point, point) {
            let projection = o.shape.project_point(&o.pose, &pt, true);
            let offset = point - projection.point.coords;
            let distance = if projection.is_inside {
                0.0
            } else {
                offset.norm()
            };
            let gradient = if distance > 0.0 {
                offset / distance
            } else {
                Vec3::zeros()
            };
            features.push((distance, [gradient]));
        }
        features
    }

    /// The distance from `point` to the nearest obstacle or the floor within reach (no
    /// blending): what a collision is judged on.
    pub fn nearest_distance(&self, point: &Vec3) -> Option<f64> {
        smooth_min(&self.point_features(point), 0.0).map(|(d, _)| d)
    }

    fn near<'a>(&'a self, lo: &Vec3, hi: &Vec3) -> impl Iterator<Item = &'a Obstacle> + 'a {
        let (lo, hi) = (*lo, *hi);
        self.obstacles.iter().filter(move |o| {
            let gap = Vector3::from_fn(|a, _| {
                (o.aabb.mins[a] - hi[a])
                    .max(lo[a] - o.aabb.maxs[a])
                    .max(0.0)
            });
            gap.norm() <= self.reach
        })
    }
}

impl Obstacles for ObstacleMap {
    fn nearest_name(&self, point: &Vec3) -> Option<String> {
        let features = self.point_features(point);
        let floor = usize::from(point.z - self.floor <= self.reach);
        let (index, _) = features
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.0.total_cmp(&b.1.0))?;
        if index < floor {
            return Some("world.floor".to_owned());
        }
        self.near(point, point)
            .nth(index - floor)
            .map(|o| o.name.clone())
    }

    fn point_clearance(&self, point: &Vec3) -> Option<PointClearance> {
        smooth_min(&self.point_features(point), self.blend)
            .map(|(distance, [gradient])| PointClearance { distance, gradient })
    }

    fn segment_clearance(&self, a: &Vec3, b: &Vec3) -> Option<SegmentClearance> {
        let segment = Segment::new(Point3::from(*a), Point3::from(*b));
        let identity = Isometry3::identity();
        let ab = b - a;
        let mut features: Vec<(f64, [Vec3; 2])> = Vec::new();
        for o in self.near(&a.inf(b), &a.sup(b)) {
            let closest =
                query::closest_points(&identity, &segment, &o.pose, o.shape.as_ref(), f64::MAX)
                    .expect("convex shapes are supported");
            match closest {
                ClosestPoints::Intersecting => features.push((0.0, [Vec3::zeros(); 2])),
                ClosestPoints::WithinMargin(on_segment, on_obstacle) => {
                    let offset = on_segment - on_obstacle;
                    let distance = offset.norm();
                    let unit = offset / distance;
                    // Envelope theorem: the closest point moves with the end points in
                    // proportion to its barycentric position along the segment.
                    let t = ((on_segment.coords - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    features.push((distance, [(1.0 - t) * unit, t * unit]));
                }
                ClosestPoints::Disjoint => {}
            }
        }
        smooth_min(&features, self.blend).map(|(distance, [gradient_a, gradient_b])| {
            SegmentClearance {
                distance,
                gradient_a,
                gradient_b,
            }
        })
    }
}
