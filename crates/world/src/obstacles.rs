use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, Segment, Shape};
use rigidity::Vec3;
use rigidity::weights::{Obstacles, PointClearance, SegmentClearance};
use scenario::WorldConfig;

struct Obstacle {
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
}

impl ObstacleMap {
    pub fn new(config: &WorldConfig, reach: f64) -> Self {
        let mut obstacles = Vec::new();
        let mut push = |pose: Isometry3<f64>, shape: Box<dyn Shape>| {
            let aabb = shape.compute_aabb(&pose);
            obstacles.push(Obstacle { pose, shape, aabb });
        };
        for b in &config.boxes {
            push(
                Isometry3::translation(b.center[0], b.center[1], b.center[2]),
                Box::new(Cuboid::new(Vector3::from(b.half_extents))),
            );
        }
        for c in &config.cylinders {
            // parry's cylinder axis is y; turn it to z.
            let rotation =
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
            let centre = Translation3::new(c.center[0], c.center[1], 0.5 * (c.z_min + c.z_max));
            push(
                Isometry3::from_parts(centre, rotation),
                Box::new(Cylinder::new(0.5 * (c.z_max - c.z_min), c.radius)),
            );
        }
        for s in &config.spheres {
            push(
                Isometry3::translation(s.center[0], s.center[1], s.center[2]),
                Box::new(Ball::new(s.radius)),
            );
        }
        Self {
            obstacles,
            floor: config.floor,
            reach,
        }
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
    fn point_clearance(&self, point: &Vec3) -> Option<PointClearance> {
        let pt = Point3::from(*point);
        let height = point.z - self.floor;
        let mut best = (height <= self.reach).then(|| PointClearance {
            distance: height.max(0.0),
            gradient: Vec3::z(),
        });
        for o in self.near(point, point) {
            let projection = o.shape.project_point(&o.pose, &pt, true);
            let offset = point - projection.point.coords;
            let distance = if projection.is_inside {
                0.0
            } else {
                offset.norm()
            };
            if best.is_none_or(|b| distance < b.distance) {
                let gradient = if distance > 0.0 {
                    offset / distance
                } else {
                    Vec3::zeros()
                };
                best = Some(PointClearance { distance, gradient });
            }
        }
        best
    }

    fn segment_clearance(&self, a: &Vec3, b: &Vec3) -> Option<SegmentClearance> {
        let segment = Segment::new(Point3::from(*a), Point3::from(*b));
        let identity = Isometry3::identity();
        let ab = b - a;
        let mut best: Option<SegmentClearance> = None;
        for o in self.near(&a.inf(b), &a.sup(b)) {
            let closest =
                query::closest_points(&identity, &segment, &o.pose, o.shape.as_ref(), f64::MAX)
                    .expect("convex shapes are supported");
            let clearance = match closest {
                ClosestPoints::Intersecting => SegmentClearance {
                    distance: 0.0,
                    gradient_a: Vec3::zeros(),
                    gradient_b: Vec3::zeros(),
                },
                ClosestPoints::WithinMargin(on_segment, on_obstacle) => {
                    let offset = on_segment - on_obstacle;
                    let distance = offset.norm();
                    let unit = offset / distance;
                    // Envelope theorem: the closest point moves with the end points in
                    // proportion to its barycentric position along the segment.
                    let t = ((on_segment.coords - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    SegmentClearance {
                        distance,
                        gradient_a: (1.0 - t) * unit,
                        gradient_b: t * unit,
                    }
                }
                ClosestPoints::Disjoint => continue,
            };
            if best.is_none_or(|b| clearance.distance < b.distance) {
                best = Some(clearance);
            }
        }
        best
    }
}
