use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, Segment, Shape};
use rigidity::Vec3;
use rigidity::weights::{Obstacles, PointClearance, SegmentClearance};
use scenario::WorldConfig;
use smallvec::SmallVec;

use crate::closest::{self, Closest};

struct Obstacle {
    /// Its config path, e.g. `world.cylinders[2]`.
    name: String,
    pose: Isometry3<f64>,
    shape: Box<dyn Shape>,
    aabb: Aabb,
    form: Form,
}

/// The shape's parameters for the closed-form segment queries ([`crate::closest`]).
#[derive(Clone, Copy)]
enum Form {
    Box {
        center: Vec3,
        half_extents: Vec3,
    },
    UprightCylinder {
        axis: (f64, f64),
        radius: f64,
        heights: (f64, f64),
    },
    Ball {
        center: Vec3,
        radius: f64,
    },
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
    /// A bounding volume hierarchy over the obstacles' AABBs when there are more than
    /// [`BVH_MIN_OBSTACLES`]: a query then visits the obstacles near it, not all.
    bvh: Option<Bvh>,
}

/// Up to this many obstacles a linear scan of their AABBs is as fast as a tree walk.
const BVH_MIN_OBSTACLES: usize = 12;

/// Distances to the features near a query and their gradients; a query rarely has more
/// than a few, kept off the heap (two per tick and robot or link).
type Features<const G: usize> = SmallVec<[(f64, [Vec3; G]); 8]>;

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
    // One feature (the common case) is its own smooth minimum: exp(0) = 1 and ln(1) = 0
    // exactly, so skipping them changes no bit.
    if blend <= 0.0 || features.len() == 1 {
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
        let mut push = |name: String, pose: Isometry3<f64>, shape: Box<dyn Shape>, form| {
            let aabb = shape.compute_aabb(&pose);
            obstacles.push(Obstacle {
                name,
                pose,
                shape,
                aabb,
                form,
            });
        };
        for (k, b) in config.boxes.iter().enumerate() {
            push(
                format!("world.boxes[{k}]"),
                Isometry3::translation(b.center[0], b.center[1], b.center[2]),
                Box::new(Cuboid::new(Vector3::from(b.half_extents))),
                Form::Box {
                    center: Vec3::from(b.center),
                    half_extents: Vec3::from(b.half_extents),
                },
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
                Form::UprightCylinder {
                    axis: (c.center[0], c.center[1]),
                    radius: c.radius,
                    heights: (c.z_min, c.z_max),
                },
            );
        }
        for (k, s) in config.spheres.iter().enumerate() {
            push(
                format!("world.spheres[{k}]"),
                Isometry3::translation(s.center[0], s.center[1], s.center[2]),
                Box::new(Ball::new(s.radius)),
                Form::Ball {
                    center: Vec3::from(s.center),
                    radius: s.radius,
                },
            );
        }
        let bvh = (obstacles.len() > BVH_MIN_OBSTACLES).then(|| {
            Bvh::from_iter(
                BvhBuildStrategy::Binned,
                obstacles.iter().map(|o| o.aabb).enumerate(),
            )
        });
        Self {
            bvh,
            obstacles,
            floor: config.floor,
            reach: reach + BLEND_REACH * config.clearance_blend,
            blend: config.clearance_blend,
        }
    }

    /// The floor (when within reach) and every obstacle near `point`: distance and the
    /// gradient of the distance.
    fn point_features(&self, point: &Vec3) -> Features<1> {
        let height = point.z - self.floor;
        let mut features = Features::new();
        if height <= self.reach {
            features.push((height.max(0.0), [Vec3::z()]));
        }
        for o in self.near(point, point) {
            features.push(match o.closest_to_point(point) {
                Some(on_solid) => {
                    let offset = point - on_solid;
                    let distance = offset.norm();
                    (distance, [offset / distance])
                }
                None => (0.0, [Vec3::zeros()]),
            });
        }
        features
    }

    /// The distance from `point` to the nearest obstacle or the floor within reach (no
    /// blending): what a collision is judged on.
    pub fn nearest_distance(&self, point: &Vec3) -> Option<f64> {
        smooth_min(&self.point_features(point), 0.0).map(|(d, _)| d)
    }

    /// [`ObstacleMap::nearest_distance`] and the weights' blended
    /// [`Obstacles::point_clearance`] from one set of closest-point queries.
    pub fn nearest_and_clearance(&self, point: &Vec3) -> (Option<f64>, Option<PointClearance>) {
        let features = self.point_features(point);
        (
            smooth_min(&features, 0.0).map(|(d, _)| d),
            smooth_min(&features, self.blend)
                .map(|(distance, [gradient])| PointClearance { distance, gradient }),
        )
    }

    /// The obstacles whose AABB is within `reach` of the box `lo`–`hi`, in the order of
    /// the configuration (the smooth minimum sums in that order, with or without a tree).
    fn near(&self, lo: &Vec3, hi: &Vec3) -> SmallVec<[&Obstacle; 8]> {
        let reach_sq = self.reach * self.reach;
        let within = |o: &Obstacle| {
            // Most obstacles are far along some axis: that one gap decides.
            let mut gap_sq = 0.0;
            for a in 0..3 {
                let gap = (o.aabb.mins[a] - hi[a])
                    .max(lo[a] - o.aabb.maxs[a])
                    .max(0.0);
                if gap > self.reach {
                    return false;
                }
                gap_sq += gap * gap;
            }
            gap_sq <= reach_sq
        };
        match &self.bvh {
            None => self.obstacles.iter().filter(|o| within(o)).collect(),
            Some(bvh) => {
                // The tree answers boxes: the query box grown by the reach holds every
                // obstacle within it (and some at the corners, which `within` drops). A
                // hair more than the reach, so that rounding in the growth never drops one
                // that `within` takes at exactly the reach.
                let margin = Vec3::repeat(self.reach * (1.0 + 1e-9) + 1e-9);
                let grown = Aabb::new((lo - margin).into(), (hi + margin).into());
                let mut ids: SmallVec<[u32; 8]> = bvh.intersect_aabb(&grown).collect();
                ids.sort_unstable();
                ids.iter()
                    .map(|&k| &self.obstacles[k as usize])
                    .filter(|o| within(o))
                    .collect()
            }
        }
    }
}

impl Obstacle {
    /// In closed form where [`crate::closest`] has one, else by parry's GJK.
    /// The solid's point closest to `point` in closed form; `None` when `point` is inside
    /// or on it.
    fn closest_to_point(&self, point: &Vec3) -> Option<Vec3> {
        match self.form {
            Form::Box {
                center,
                half_extents,
            } => closest::point_box(point, &center, &half_extents),
            Form::UprightCylinder {
                axis,
                radius,
                heights,
            } => closest::point_upright_cylinder(point, axis, radius, heights),
            Form::Ball { center, radius } => closest::point_ball(point, &center, radius),
        }
    }

    /// `None` when GJK finds them disjoint beyond its margin (which is infinite here).
    fn closest_to_segment(&self, a: &Vec3, b: &Vec3) -> Option<Closest> {
        let exact = match self.form {
            Form::Box {
                center,
                half_extents,
            } => Some(closest::segment_box(a, b, &center, &half_extents)),
            Form::UprightCylinder {
                axis,
                radius,
                heights,
            } => closest::segment_upright_cylinder(a, b, axis, radius, heights),
            Form::Ball { center, radius } => Some(closest::segment_ball(a, b, &center, radius)),
        };
        exact.or_else(|| self.closest_to_segment_by_gjk(a, b))
    }

    fn closest_to_segment_by_gjk(&self, a: &Vec3, b: &Vec3) -> Option<Closest> {
        let segment = Segment::new(Point3::from(*a), Point3::from(*b));
        let closest = query::closest_points(
            &Isometry3::identity(),
            &segment,
            &self.pose,
            self.shape.as_ref(),
            f64::MAX,
        )
        .expect("convex shapes are supported");
        match closest {
            ClosestPoints::WithinMargin(on_segment, on_solid) => {
                let ab = b - a;
                let t = ((on_segment.coords - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                Some(Closest::Apart {
                    t,
                    on_segment: on_segment.coords,
                    on_solid: on_solid.coords,
                })
            }
            ClosestPoints::Intersecting => Some(Closest::Meets),
            ClosestPoints::Disjoint => None,
        }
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
            .get(index - floor)
            .map(|o| o.name.clone())
    }

    fn point_clearance(&self, point: &Vec3) -> Option<PointClearance> {
        smooth_min(&self.point_features(point), self.blend)
            .map(|(distance, [gradient])| PointClearance { distance, gradient })
    }

    fn segment_clearance(&self, a: &Vec3, b: &Vec3) -> Option<SegmentClearance> {
        let mut features = Features::<2>::new();
        for o in self.near(&a.inf(b), &a.sup(b)) {
            match o.closest_to_segment(a, b) {
                None => {}
                Some(Closest::Meets) => features.push((0.0, [Vec3::zeros(); 2])),
                Some(Closest::Apart {
                    t,
                    on_segment,
                    on_solid,
                }) => {
                    let offset = on_segment - on_solid;
                    let distance = offset.norm();
                    let unit = offset / distance;
                    // Envelope theorem: the closest point moves with the end points in
                    // proportion to its barycentric position along the segment.
                    features.push((distance, [(1.0 - t) * unit, t * unit]));
                }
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

#[cfg(test)]
mod tests;
