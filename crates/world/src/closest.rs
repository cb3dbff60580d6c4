//! Closest points between a line segment (or a point) and the obstacle shapes, in closed
//! form.
//!
//! World sensing asks for the line-of-sight clearance of every link at every tick; parry's
//! GJK answered it in ~45 % of a six-robot run's time. These exact forms give the same
//! points (tested against parry) at a fraction of the cost; a case without a closed form
//! here returns `None` and the caller asks parry.

use rigidity::Vec3;

/// How a segment `a + t (b − a)`, `t ∈ [0, 1]`, lies against a convex solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Closest {
    /// The segment touches or enters the solid.
    Meets,
    /// Apart: the closest point on the segment (at parameter `t`) and on the solid.
    Apart {
        t: f64,
        on_segment: Vec3,
        on_solid: Vec3,
    },
}

/// Below this distance a segment counts as touching: its direction away from the solid
/// is not defined.
const TOUCH: f64 = 1e-12;

fn apart(a: &Vec3, d: &Vec3, t: f64, on_solid: Vec3) -> Closest {
    let on_segment = a + t * d;
    if (on_segment - on_solid).norm() <= TOUCH {
        Closest::Meets
    } else {
        Closest::Apart {
            t,
            on_segment,
            on_solid,
        }
    }
}

/// The parameter of the point of the line `a + t d` closest to `target`, clamped to `[lo, hi]`.
fn clamped_projection(offset_dot: f64, d_sq: f64, lo: f64, hi: f64) -> f64 {
    if d_sq > 0.0 {
        (-offset_dot / d_sq).clamp(lo, hi)
    } else {
        lo
    }
}

/// Segment against a ball.
pub(crate) fn segment_ball(a: &Vec3, b: &Vec3, center: &Vec3, radius: f64) -> Closest {
    let d = b - a;
    let t = clamped_projection((a - center).dot(&d), d.norm_squared(), 0.0, 1.0);
    let offset = a + t * d - center;
    let distance = offset.norm();
    if distance <= radius + TOUCH {
        return Closest::Meets;
    }
    apart(a, &d, t, center + offset * (radius / distance))
}

/// Segment against an axis-aligned box. The squared distance to the box along the segment
/// is convex and piecewise quadratic in t, its pieces split where a coordinate crosses a
/// face's plane: the least of each piece's clamped minimiser is the minimum.
pub(crate) fn segment_box(a: &Vec3, b: &Vec3, center: &Vec3, half_extents: &Vec3) -> Closest {
    let d = b - a;
    let (lo, hi) = (center - half_extents, center + half_extents);
    let mut cuts = [0.0; 8];
    let mut count = 0;
    let mut push = |t: f64| {
        cuts[count] = t;
        count += 1;
    };
    push(0.0);
    push(1.0);
    for k in 0..3 {
        if d[k] != 0.0 {
            for plane in [lo[k], hi[k]] {
                let t = (plane - a[k]) / d[k];
                if t > 0.0 && t < 1.0 {
                    push(t);
                }
            }
        }
    }
    let cuts = &mut cuts[..count];
    cuts.sort_by(f64::total_cmp);
    let clamp_to_box = |p: &Vec3| Vec3::from_fn(|k, _| p[k].clamp(lo[k], hi[k]));
    let mut best: Option<(f64, f64, Vec3)> = None;
    let mut consider = |t: f64| {
        let p = a + t * d;
        let q = clamp_to_box(&p);
        let distance_sq = (p - q).norm_squared();
        if best.is_none_or(|(s, _, _)| distance_sq < s) {
            best = Some((distance_sq, t, q));
        }
    };
    if d.norm_squared() == 0.0 {
        consider(0.0);
    }
    for piece in cuts.windows(2) {
        let (t0, t1) = (piece[0], piece[1]);
        if t1 <= t0 {
            continue;
        }
        // Which face plane each coordinate is beyond on this piece (none: inside the slab).
        let middle = a + 0.5 * (t0 + t1) * d;
        let (mut offset_dot, mut d_sq) = (0.0, 0.0);
        for k in 0..3 {
            let plane = if middle[k] < lo[k] {
                lo[k]
            } else if middle[k] > hi[k] {
                hi[k]
            } else {
                continue;
            };
            offset_dot += (a[k] - plane) * d[k];
            d_sq += d[k] * d[k];
        }
        consider(clamped_projection(offset_dot, d_sq, t0, t1));
    }
    let (_, t, on_solid) = best.expect("a segment has at least one piece");
    apart(a, &d, t, on_solid)
}

/// Segment against an upright (z-axis) cylinder, when the whole segment lies within the
/// cylinder's height: then the distance is radial only, least where the segment passes
/// closest to the axis. `None` when the segment reaches above or below it (its caps then
/// matter; the caller asks GJK).
pub(crate) fn segment_upright_cylinder(
    a: &Vec3,
    b: &Vec3,
    axis: (f64, f64),
    radius: f64,
    heights: (f64, f64),
) -> Option<Closest> {
    if a.z.min(b.z) < heights.0 || a.z.max(b.z) > heights.1 {
        return None;
    }
    let d = b - a;
    let (ex, ey) = (a.x - axis.0, a.y - axis.1);
    let t = clamped_projection(ex * d.x + ey * d.y, d.x * d.x + d.y * d.y, 0.0, 1.0);
    let p = a + t * d;
    let (rx, ry) = (p.x - axis.0, p.y - axis.1);
    let rho = (rx * rx + ry * ry).sqrt();
    if rho <= radius + TOUCH {
        return Some(Closest::Meets);
    }
    let scale = radius / rho;
    Some(apart(
        a,
        &d,
        t,
        Vec3::new(axis.0 + rx * scale, axis.1 + ry * scale, p.z),
    ))
}

/// The point of an axis-aligned box closest to `p`; `None` when `p` is inside or on it.
pub(crate) fn point_box(p: &Vec3, center: &Vec3, half_extents: &Vec3) -> Option<Vec3> {
    let (lo, hi) = (center - half_extents, center + half_extents);
    let q = Vec3::from_fn(|k, _| p[k].clamp(lo[k], hi[k]));
    (q != *p).then_some(q)
}

/// The point of a ball closest to `p`; `None` when `p` is inside or on it.
pub(crate) fn point_ball(p: &Vec3, center: &Vec3, radius: f64) -> Option<Vec3> {
    let offset = p - center;
    let distance = offset.norm();
    (distance > radius).then(|| center + offset * (radius / distance))
}

/// The point of an upright (z-axis) cylinder closest to `p`; `None` when `p` is inside
/// or on it.
pub(crate) fn point_upright_cylinder(
    p: &Vec3,
    axis: (f64, f64),
    radius: f64,
    heights: (f64, f64),
) -> Option<Vec3> {
    let (rx, ry) = (p.x - axis.0, p.y - axis.1);
    let rho = (rx * rx + ry * ry).sqrt();
    let scale = if rho > radius { radius / rho } else { 1.0 };
    let q = Vec3::new(
        axis.0 + rx * scale,
        axis.1 + ry * scale,
        p.z.clamp(heights.0, heights.1),
    );
    (q != *p).then_some(q)
}
