//! The world against closed forms: obstacle clearances, their gradients, quadrotor
//! tracking, the sensing gate and collision detection.

use rigidity::Vec3;
use rigidity::weights::{Obstacles, WeightParams, pair_weights};
use scenario::{BoxObstacle, CylinderObstacle, Quadrotor, Scenario, SphereObstacle, WorldConfig};
use world::{ObstacleMap, World, hover_state, rk4_step};

fn world_config() -> WorldConfig {
    WorldConfig {
        boxes: vec![BoxObstacle {
            center: [10.0, 0.0, 2.0],
            half_extents: [1.0, 2.0, 2.0],
        }],
        cylinders: vec![CylinderObstacle {
            center: [0.0, 0.0],
            radius: 0.5,
            z_min: 0.0,
            z_max: 6.0,
        }],
        spheres: vec![SphereObstacle {
            center: [-8.0, 0.0, 3.0],
            radius: 1.0,
        }],
        floor: -100.0,
        ..WorldConfig::default()
    }
}

fn map() -> ObstacleMap {
    ObstacleMap::new(&world_config(), 100.0)
}

#[test]
fn point_clearance_matches_closed_forms() {
    let obstacles = map();
    // Beside the pillar: radial distance minus radius, gradient radial.
    let c = obstacles
        .point_clearance(&Vec3::new(2.0, 1.0, 3.0))
        .unwrap();
    assert!((c.distance - (5.0_f64.sqrt() - 0.5)).abs() < 1e-9);
    assert!((c.gradient - Vec3::new(2.0, 1.0, 0.0).normalize()).norm() < 1e-9);
    // Above the pillar's top: vertical distance.
    let c = obstacles
        .point_clearance(&Vec3::new(0.1, 0.0, 7.5))
        .unwrap();
    assert!((c.distance - 1.5).abs() < 1e-9 && (c.gradient - Vec3::z()).norm() < 1e-9);
    // In front of the box face x = 9.
    let c = obstacles
        .point_clearance(&Vec3::new(7.0, 0.5, 2.5))
        .unwrap();
    assert!((c.distance - 2.0).abs() < 1e-9 && (c.gradient + Vec3::x()).norm() < 1e-9);
    // Near the sphere.
    let c = obstacles
        .point_clearance(&Vec3::new(-8.0, 0.0, 6.0))
        .unwrap();
    assert!((c.distance - 2.0).abs() < 1e-9);
    // The floor counts for robots.
    let floor = ObstacleMap::new(
        &WorldConfig {
            floor: 0.5,
            ..WorldConfig::default()
        },
        2.0,
    );
    let c = floor.point_clearance(&Vec3::new(0.0, 0.0, 1.7)).unwrap();
    assert!((c.distance - 1.2).abs() < 1e-12 && c.gradient == Vec3::z());
    // Reach 2 m, widened by 8 δ = 0.8 m for the smooth minimum.
    assert!(
        floor.point_clearance(&Vec3::new(0.0, 0.0, 3.4)).is_none(),
        "beyond reach"
    );
}

/// Near the floor and a pillar at once, the clearance is the smooth minimum
/// `−δ ln(e^{−d1/δ} + e^{−d2/δ})` of the two closed-form distances, its gradient is the
/// finite difference of it, and the gradient turns continuously where the nearest
/// feature changes (with δ = 0 it jumps from the pillar's radial direction to z).
#[test]
fn blended_clearance_is_the_smooth_minimum_with_a_continuous_gradient() {
    let config = |blend: f64| WorldConfig {
        cylinders: vec![CylinderObstacle {
            center: [0.0, 0.0],
            radius: 0.5,
            z_min: 0.0,
            z_max: 6.0,
        }],
        floor: 0.0,
        clearance_blend: blend,
        ..WorldConfig::default()
    };
    let blend = 0.1;
    let blended = ObstacleMap::new(&config(blend), 2.0);
    let nearest = ObstacleMap::new(&config(0.0), 2.0);
    // Radial distance 1.3 − 0.5 = 0.8 m from the pillar; height z from the floor.
    let at = |z: f64| Vec3::new(1.3, 0.0, z);
    for z in [0.6, 0.75, 0.8, 0.85, 1.0] {
        let c = blended.point_clearance(&at(z)).unwrap();
        let closed = -blend * ((-0.8_f64 / blend).exp() + (-z / blend).exp()).ln();
        assert!(
            (c.distance - closed).abs() < 1e-9,
            "z {z}: {} vs {closed}",
            c.distance
        );
        let h = 1e-6;
        for axis in 0..3 {
            let mut e = Vec3::zeros();
            e[axis] = h;
            let fd = (blended.point_clearance(&(at(z) + e)).unwrap().distance
                - blended.point_clearance(&(at(z) - e)).unwrap().distance)
                / (2.0 * h);
            assert!(
                (fd - c.gradient[axis]).abs() < 1e-6,
                "z {z} axis {axis}: {fd} vs {}",
                c.gradient[axis]
            );
        }
    }
    // Across the switch (z = 0.8), 2 mm apart.
    let (below, above) = (at(0.799), at(0.801));
    let jump = |map: &ObstacleMap| {
        (map.point_clearance(&below).unwrap().gradient
            - map.point_clearance(&above).unwrap().gradient)
            .norm()
    };
    assert!(
        jump(&nearest) > 1.0,
        "the nearest feature's gradient jumps: {}",
        jump(&nearest)
    );
    assert!(
        jump(&blended) < 0.05,
        "the blend turns smoothly: {}",
        jump(&blended)
    );
    // Collisions are judged on the exact nearest distance.
    assert!((blended.nearest_distance(&at(0.6)).unwrap() - 0.6).abs() < 1e-12);
}

#[test]
fn segment_clearance_matches_closed_form_and_finite_differences() {
    let obstacles = map();
    // A segment passing the pillar at 1.5 m from its axis, closest at its middle.
    let (a, b) = (Vec3::new(-3.0, 1.5, 2.0), Vec3::new(3.0, 1.5, 2.0));
    let c = obstacles.segment_clearance(&a, &b).unwrap();
    assert!((c.distance - 1.0).abs() < 1e-6, "distance {}", c.distance);
    assert!((c.gradient_a - Vec3::new(0.0, 0.5, 0.0)).norm() < 1e-5);
    assert!((c.gradient_b - Vec3::new(0.0, 0.5, 0.0)).norm() < 1e-5);
    // Finite differences at generic segments near each obstacle.
    let h = 1e-5;
    for (a, b) in [
        (Vec3::new(-2.0, 1.2, 1.0), Vec3::new(1.5, 2.0, 3.5)),
        (Vec3::new(7.0, -3.0, 1.0), Vec3::new(8.0, 3.5, 2.5)),
        (Vec3::new(-10.0, 1.8, 2.0), Vec3::new(-6.5, 2.2, 4.5)),
    ] {
        let c = obstacles.segment_clearance(&a, &b).unwrap();
        for axis in 0..3 {
            let mut e = Vec3::zeros();
            e[axis] = h;
            let da = (obstacles.segment_clearance(&(a + e), &b).unwrap().distance
                - obstacles.segment_clearance(&(a - e), &b).unwrap().distance)
                / (2.0 * h);
            let db = (obstacles.segment_clearance(&a, &(b + e)).unwrap().distance
                - obstacles.segment_clearance(&a, &(b - e)).unwrap().distance)
                / (2.0 * h);
            assert!(
                (c.gradient_a[axis] - da).abs() < 1e-4,
                "grad_a[{axis}] {} vs {da}",
                c.gradient_a[axis]
            );
            assert!(
                (c.gradient_b[axis] - db).abs() < 1e-4,
                "grad_b[{axis}] {} vs {db}",
                c.gradient_b[axis]
            );
        }
    }
    // A segment through the pillar intersects it.
    let c = obstacles
        .segment_clearance(&Vec3::new(-2.0, 0.0, 2.0), &Vec3::new(2.0, 0.0, 2.0))
        .unwrap();
    assert_eq!(c.distance, 0.0);
}

#[test]
fn weight_gradients_through_parry_obstacles_match_finite_differences() {
    let params = WeightParams::default();
    let obstacles = map();
    // Three robots straddling the pillar so that line-of-sight and collision factors act.
    let positions = vec![
        Vec3::new(-2.0, 1.8, 2.0),
        Vec3::new(2.1, 1.9, 2.4),
        Vec3::new(0.3, -1.9, 2.2),
        Vec3::new(1.2, 3.6, 3.9),
    ];
    let pairs = pair_weights(&params, &positions, &obstacles);
    assert!(
        pairs
            .iter()
            .any(|p| p.factors.gamma_los > 0.0 && p.factors.gamma_los < 1.0)
    );
    let h = 1e-6;
    for (index, pair) in pairs.iter().enumerate() {
        for k in 0..positions.len() {
            for axis in 0..3 {
                let mut p = positions.clone();
                p[k][axis] += h;
                let plus = pair_weights(&params, &p, &obstacles)[index].weight;
                p[k][axis] -= 2.0 * h;
                let minus = pair_weights(&params, &p, &obstacles)[index].weight;
                let numeric = (plus - minus) / (2.0 * h);
                assert!(
                    (pair.gradient[k][axis] - numeric).abs() < 1e-4,
                    "dW{}{}/dp{k}[{axis}]",
                    pair.u,
                    pair.v
                );
            }
        }
    }
}

#[test]
fn quadrotor_tracks_a_constant_velocity_reference() {
    let model = Quadrotor::default();
    let dt = 1e-3;
    let velocity = Vec3::new(0.4, -0.3, 0.1);
    let mut reference = Vec3::new(0.0, 0.0, 3.0);
    let mut state = hover_state(reference);
    let mut max_tilt: f64 = 0.0;
    for _ in 0..10_000 {
        state = rk4_step(&model, &state, &reference, &velocity, dt);
        reference += dt * velocity;
        max_tilt = max_tilt.max(state.thrust.xy().norm().atan2(state.thrust.z).to_degrees());
    }
    // Velocity feed-forward and drag compensation: no steady-state error.
    assert!(
        (state.position - reference).norm() < 1e-4,
        "tracking error {}",
        (state.position - reference).norm()
    );
    assert!((state.velocity - velocity).norm() < 1e-4);
    assert!(max_tilt <= model.max_tilt_deg + 1e-6);
    // Hover is an equilibrium.
    let still = rk4_step(
        &model,
        &hover_state(Vec3::new(1.0, 2.0, 3.0)),
        &Vec3::new(1.0, 2.0, 3.0),
        &Vec3::zeros(),
        dt,
    );
    assert!((still.position - Vec3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
}

#[test]
fn tilt_limit_holds_for_a_large_step() {
    let model = Quadrotor::default();
    let mut state = hover_state(Vec3::new(0.0, 0.0, 3.0));
    let target = Vec3::new(20.0, 0.0, 3.0);
    for _ in 0..2000 {
        state = rk4_step(&model, &state, &target, &Vec3::zeros(), 1e-3);
        let tilt = state.thrust.xy().norm().atan2(state.thrust.z).to_degrees();
        assert!(tilt <= model.max_tilt_deg + 1e-6, "tilt {tilt}");
        assert!(state.thrust.norm() <= model.max_thrust + 1e-9);
    }
}

fn two_robot_world(a: [f64; 3], b: [f64; 3], extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "pair"
[agents]
positions = [{a:?}, {b:?}, [0.0, 8.0, 3.0]]
[[world.cylinders]]
center = [0.0, 0.0]
radius = 0.5
z_min = 0.0
z_max = 8.0
{extra}
"#
    );
    // Three agents are never rigid here; the world only needs a valid config.
    Scenario::from_toml_str(&text, "pair", &[]).unwrap()
}

#[test]
fn links_are_gated_by_range_and_line_of_sight() {
    // Robots 0 and 1 on either side of the pillar: occluded.
    let mut world = World::new(&two_robot_world([-2.0, 0.0, 3.0], [2.0, 0.0, 3.0], ""));
    let m = world.sense();
    assert!(
        m[0].links.iter().all(|l| l.partner != 1),
        "occluded link sensed"
    );
    // Off to the side by 2 m: the segment clears the pillar by 1.5 m > l_min.
    let mut world = World::new(&two_robot_world([-2.0, 2.0, 3.0], [2.0, 2.0, 3.0], ""));
    let m = world.sense();
    let link = m[0].links.iter().find(|l| l.partner == 1).expect("sensed");
    assert!((link.range - 4.0).abs() < 1e-12);
    assert!((link.los_clearance.unwrap() - 1.5).abs() < 1e-6);
    // Out of range (D = 6).
    let mut world = World::new(&two_robot_world([-3.5, 2.0, 3.0], [3.5, 2.0, 3.0], ""));
    assert!(world.sense()[0].links.iter().all(|l| l.partner != 1));
}

#[test]
fn noisy_ranges_are_shared_by_both_ends_and_seeded() {
    let config = two_robot_world(
        [-2.0, 2.0, 3.0],
        [2.0, 2.0, 3.0],
        "[sensing]\nrange_noise = 0.05\n",
    );
    let (mut a, mut b) = (World::new(&config), World::new(&config));
    let (ma, mb) = (a.sense(), b.sense());
    let r01 = ma[0].links.iter().find(|l| l.partner == 1).unwrap().range;
    let r10 = ma[1].links.iter().find(|l| l.partner == 0).unwrap().range;
    assert_eq!(r01, r10, "two-way ranging: one draw per pair");
    assert_ne!(r01, 4.0, "noise applied");
    assert_eq!(ma, mb, "same seed, same draws");
}

#[test]
fn collisions_are_detected_once_per_contact() {
    let config = two_robot_world([-2.0, 3.0, 3.0], [2.0, 3.0, 3.0], "");
    let mut world = World::new(&config);
    // Drive the two robots into each other at 1 m/s for 3 s.
    for _ in 0..1500 {
        world.step(&[
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::zeros(),
        ]);
    }
    let robot_contacts: Vec<_> = world
        .collisions()
        .iter()
        .filter(|c| c.what == "robots 0-1")
        .collect();
    assert_eq!(robot_contacts.len(), 1, "{:?}", world.collisions());
    assert!(world.min_pair_distance() < 0.5);
    // Drive robot 2 into the floor.
    let mut world = World::new(&config);
    for _ in 0..3000 {
        world.step(&[Vec3::zeros(), Vec3::zeros(), Vec3::new(0.0, 0.0, -1.0)]);
    }
    assert!(
        world
            .collisions()
            .iter()
            .any(|c| c.what == "robot 2 - floor")
    );
}

/// The range of link 0–1 in each of `ticks` consecutive sensings (None: missing), the
/// robots held still.
fn ranges_01(config: &Scenario, ticks: usize) -> Vec<Option<(f64, f64)>> {
    let mut world = World::new(config);
    (0..ticks)
        .map(|_| {
            let m = world.sense();
            world.step(&[Vec3::zeros(); 3]);
            let at =
                |i: usize, j: usize| m[i].links.iter().find(|l| l.partner == j).map(|l| l.range);
            match (at(0, 1), at(1, 0)) {
                (Some(a), Some(b)) => Some((a, b)),
                (None, None) => None,
                other => panic!("one end only: {other:?}"),
            }
        })
        .collect()
}

/// Dropouts remove a link's measurement at both ends at the configured rate; outliers
/// add their size at the configured rate; neither is an edge event, and both are seeded.
#[test]
fn dropouts_and_outliers_hit_both_ends_at_their_rates() {
    let config = two_robot_world(
        [-2.0, 2.0, 3.0],
        [2.0, 2.0, 3.0],
        "[sensing]\ndropout = 0.1\noutliers = { rate = 0.05, size = 1.0 }\n",
    );
    let ticks = 20_000;
    let ranges = ranges_01(&config, ticks);
    assert_eq!(ranges, ranges_01(&config, ticks), "seeded");
    let missing = ranges.iter().filter(|r| r.is_none()).count() as f64 / ticks as f64;
    // Binomial: σ = sqrt(0.1·0.9/20000) ≈ 0.002.
    assert!((missing - 0.1).abs() < 0.01, "dropout share {missing}");
    let present: Vec<(f64, f64)> = ranges.iter().flatten().copied().collect();
    assert!(
        present.iter().all(|(a, b)| a == b),
        "both ends see the same range"
    );
    let outliers = present
        .iter()
        .filter(|(a, _)| (*a - 5.0).abs() < 1e-9)
        .count() as f64
        / present.len() as f64;
    assert!((outliers - 0.05).abs() < 0.01, "outlier share {outliers}");
    assert!(
        present
            .iter()
            .all(|(a, _)| (*a - 4.0).abs() < 1e-9 || (*a - 5.0).abs() < 1e-9)
    );
    let mut world = World::new(&config);
    for _ in 0..1000 {
        world.sense();
    }
    assert!(world.events().is_empty(), "a dropout is not an edge loss");
}

/// With latency L, the measurements delivered at tick k are those taken at k − L ticks
/// (the first one until then), stamped with tick k.
#[test]
fn latency_delivers_the_measurements_of_l_ticks_ago() {
    let base = |extra: &str| {
        two_robot_world(
            [-2.0, 2.0, 3.0],
            [2.0, 2.0, 3.0],
            &format!("[sensing]\nrange_noise = 0.05\n{extra}"),
        )
    };
    let config = base("latency = 0.006\n");
    let lag = (0.006 * config.rates.agent_hz).round() as usize;
    assert!(lag >= 2);
    let (mut now, mut late) = (World::new(&base("")), World::new(&config));
    let mut fresh = Vec::new();
    for k in 0..10u64 {
        fresh.push(now.sense());
        let delayed = late.sense();
        assert_eq!(delayed[0].tick, k);
        let source = &fresh[(k as usize).saturating_sub(lag)];
        let range = |m: &[messages::Measurements]| m[0].links[0].range;
        assert_eq!(range(&delayed), range(source), "tick {k}");
        now.step(&[Vec3::zeros(); 3]);
        late.step(&[Vec3::zeros(); 3]);
    }
}

/// An outside operator input (`--ros2`'s stick) replaces the script of the robot it
/// steers, bounded by the operator's max_speed, and leaves the other operators' scripts.
#[test]
fn an_outside_operator_input_replaces_the_script_within_its_max_speed() {
    struct Stick;
    impl world::OperatorInputs for Stick {
        fn input(&self, agent: usize) -> Option<[f64; 3]> {
            (agent == 0).then_some([-3.0, 4.0, 0.0])
        }
    }
    let operators = r#"
[[operators]]
agent = 0
max_speed = 0.5
segments = [[0.0, 100.0, 0.2, 0.0, 0.0]]
[[operators]]
agent = 1
max_speed = 0.5
segments = [[0.0, 100.0, 0.0, 0.3, 0.0]]
"#;
    let scenario = two_robot_world([-2.0, 2.0, 3.0], [2.0, 2.0, 3.0], operators);
    let mut scripted = World::new(&scenario);
    let m = scripted.sense();
    assert!((m[0].operator_input - Vec3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
    let mut steered = World::new(&scenario);
    steered.set_operator_inputs(std::sync::Arc::new(Stick));
    let m = steered.sense();
    // (-3, 4) has speed 5: scaled to 0.5.
    assert!((m[0].operator_input - Vec3::new(-0.3, 0.4, 0.0)).norm() < 1e-12);
    assert!((m[1].operator_input - Vec3::new(0.0, 0.3, 0.0)).norm() < 1e-12);
}
