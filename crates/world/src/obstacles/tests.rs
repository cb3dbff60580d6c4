//! The closed forms against parry's GJK, which they replace, on random segments about
//! every shape: segments that pass by, graze, enter, lie inside, are axis-parallel or
//! have no length.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use scenario::{BoxObstacle, CylinderObstacle, SphereObstacle};

use super::*;

fn shapes() -> ObstacleMap {
    let config = WorldConfig {
        boxes: vec![BoxObstacle {
            center: [1.0, -2.0, 3.0],
            half_extents: [0.3, 1.5, 0.8],
        }],
        cylinders: vec![CylinderObstacle {
            center: [-1.0, 2.0],
            radius: 0.4,
            z_min: 0.0,
            z_max: 6.0,
        }],
        spheres: vec![SphereObstacle {
            center: [0.5, 0.5, 2.5],
            radius: 0.7,
        }],
        ..WorldConfig::default()
    };
    ObstacleMap::new(&config, 100.0)
}

fn random_point(rng: &mut StdRng, around: &Vec3, spread: f64) -> Vec3 {
    around + Vec3::from_fn(|_, _| rng.random_range(-spread..spread))
}

#[test]
fn closed_forms_equal_gjk_on_random_segments() {
    let map = shapes();
    let mut rng = StdRng::seed_from_u64(7);
    let mut compared = [0usize; 3];
    let mut met = [0usize; 3];
    for (k, obstacle) in map.obstacles.iter().enumerate() {
        let centre = Vec3::from(obstacle.aabb.center().coords);
        for case in 0..20_000 {
            let a = random_point(&mut rng, &centre, 3.0);
            let mut b = match case % 4 {
                // No length, then axis-parallel, then general.
                0 if case % 40 == 0 => a,
                1 => {
                    let mut b = a;
                    b[case % 3] += rng.random_range(-5.0..5.0);
                    b
                }
                _ => random_point(&mut rng, &centre, 3.0),
            };
            if case % 4 == 2 {
                // Through the middle height: the cylinder's closed form applies.
                b.z = a.z;
            }
            if let Form::UprightCylinder { heights, .. } = obstacle.form
                && (a.z.min(b.z) < heights.0 || a.z.max(b.z) > heights.1)
            {
                // GJK's own case (the next test).
                continue;
            }
            let Some(exact) = obstacle.closest_to_segment(&a, &b) else {
                panic!("{}: no answer", obstacle.name);
            };
            let gjk = obstacle.closest_to_segment_by_gjk(&a, &b).unwrap();
            compared[k] += 1;
            match (exact, gjk) {
                (Closest::Meets, Closest::Meets) => met[k] += 1,
                (
                    Closest::Apart {
                        t,
                        on_segment,
                        on_solid,
                    },
                    Closest::Apart {
                        on_segment: on_segment_gjk,
                        on_solid: on_solid_gjk,
                        ..
                    },
                ) => {
                    let distance = (on_segment - on_solid).norm();
                    let distance_gjk = (on_segment_gjk - on_solid_gjk).norm();
                    // GJK converges on a curved surface to ~1e-7 m only.
                    assert!(
                        (distance - distance_gjk).abs() < 1e-6,
                        "{} {a:?} {b:?}: {distance} against GJK's {distance_gjk}",
                        obstacle.name
                    );
                    // The closest points are unique unless the segment runs parallel to
                    // a face, so rather than GJK's points: ours are a closest pair.
                    let projection = obstacle.shape.project_point(
                        &obstacle.pose,
                        &Point3::from(on_segment),
                        true,
                    );
                    assert!(
                        (projection.point.coords - on_solid).norm() < 1e-9
                            && (a + t * (b - a) - on_segment).norm() < 1e-9
                            && (0.0..=1.0).contains(&t),
                        "{} {a:?} {b:?}: {exact:?}, projection {projection:?}",
                        obstacle.name
                    );
                }
                // GJK stops within its tolerance of contact.
                (
                    Closest::Meets,
                    Closest::Apart {
                        on_segment,
                        on_solid,
                        ..
                    },
                )
                | (
                    Closest::Apart {
                        on_segment,
                        on_solid,
                        ..
                    },
                    Closest::Meets,
                ) => {
                    assert!(
                        (on_segment - on_solid).norm() < 1e-6,
                        "{} {a:?} {b:?}: {exact:?} against {gjk:?}",
                        obstacle.name
                    );
                }
            }
        }
    }
    // Every shape saw both outcomes often enough to mean something.
    for k in 0..3 {
        assert!(
            met[k] > 500 && compared[k] - met[k] > 5_000,
            "{compared:?} {met:?}"
        );
    }
}

#[test]
fn closed_form_point_projections_equal_parrys() {
    let map = shapes();
    let mut rng = StdRng::seed_from_u64(11);
    for obstacle in &map.obstacles {
        let centre = Vec3::from(obstacle.aabb.center().coords);
        let mut inside = 0;
        for _ in 0..20_000 {
            let p = random_point(&mut rng, &centre, 2.5);
            let projection = obstacle
                .shape
                .project_point(&obstacle.pose, &Point3::from(p), true);
            match obstacle.closest_to_point(&p) {
                None => {
                    inside += 1;
                    assert!(projection.is_inside, "{} {p:?}", obstacle.name);
                }
                Some(q) => {
                    assert!(!projection.is_inside, "{} {p:?}", obstacle.name);
                    assert!(
                        (q - projection.point.coords).norm() < 1e-9,
                        "{} {p:?}: {q:?} against {projection:?}",
                        obstacle.name
                    );
                }
            }
        }
        assert!(
            inside > 200 && inside < 19_000,
            "{}: {inside}",
            obstacle.name
        );
    }
}

#[test]
fn a_segment_leaving_a_cylinders_height_is_left_to_gjk() {
    let map = shapes();
    let cylinder = &map.obstacles[1];
    let (a, b) = (Vec3::new(-1.0, 3.0, 5.0), Vec3::new(-1.0, 2.0, 7.0));
    assert_eq!(
        closest::segment_upright_cylinder(&a, &b, (-1.0, 2.0), 0.4, (0.0, 6.0)),
        None
    );
    // Above the cap: the distance is vertical, 1 m.
    let Some(Closest::Apart {
        on_segment,
        on_solid,
        ..
    }) = cylinder.closest_to_segment(&Vec3::new(-1.2, 2.0, 7.0), &Vec3::new(-0.8, 2.0, 7.0))
    else {
        panic!("apart");
    };
    assert!(((on_segment - on_solid).norm() - 1.0).abs() < 1e-9);
}

/// A forest of pillars, boxes and balls: the tree finds the same obstacles as the
/// linear scan, so every clearance is the same to the bit (and the nearest's name).
#[test]
fn the_obstacle_tree_answers_as_the_linear_scan() {
    let mut rng = StdRng::seed_from_u64(11);
    let mut config = WorldConfig {
        clearance_blend: 0.05,
        ..WorldConfig::default()
    };
    for _ in 0..40 {
        let (x, y) = (rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0));
        config.cylinders.push(CylinderObstacle {
            center: [x, y],
            radius: rng.random_range(0.1..0.6),
            z_min: 0.0,
            z_max: rng.random_range(2.0..8.0),
        });
    }
    for _ in 0..15 {
        config.boxes.push(BoxObstacle {
            center: [
                rng.random_range(-30.0..30.0),
                rng.random_range(-30.0..30.0),
                rng.random_range(0.5..6.0),
            ],
            half_extents: [
                rng.random_range(0.1..2.0),
                rng.random_range(0.1..2.0),
                rng.random_range(0.1..2.0),
            ],
        });
        config.spheres.push(SphereObstacle {
            center: [
                rng.random_range(-30.0..30.0),
                rng.random_range(-30.0..30.0),
                rng.random_range(0.5..6.0),
            ],
            radius: rng.random_range(0.1..1.0),
        });
    }
    let tree = ObstacleMap::new(&config, 1.6);
    assert!(tree.bvh.is_some());
    let mut scan = ObstacleMap::new(&config, 1.6);
    scan.bvh = None;
    let mut near_some = 0;
    for _ in 0..5000 {
        let a = random_point(&mut rng, &Vec3::new(0.0, 0.0, 4.0), 30.0);
        let b = a + random_point(&mut rng, &Vec3::zeros(), 4.0);
        let lo = a.inf(&b);
        let hi = a.sup(&b);
        let names = |m: &ObstacleMap| {
            m.near(&lo, &hi)
                .iter()
                .map(|o| o.name.clone())
                .collect::<Vec<_>>()
        };
        let found = names(&tree);
        assert_eq!(found, names(&scan), "segment {a} {b}");
        near_some += usize::from(!found.is_empty());
        assert_eq!(
            tree.segment_clearance(&a, &b),
            scan.segment_clearance(&a, &b)
        );
        assert_eq!(tree.point_clearance(&a), scan.point_clearance(&a));
        assert_eq!(tree.nearest_distance(&a), scan.nearest_distance(&a));
        assert_eq!(tree.nearest_name(&a), scan.nearest_name(&a));
    }
    // The queries met obstacles, and not all of them: both cases were compared.
    assert!(
        near_some > 200 && near_some < 4800,
        "{near_some} of 5000 near an obstacle"
    );
}
