//! Every analytic gradient against central finite differences.

mod common;

use common::{Sphere, numeric_gradient, random_positions, relative_max_error, rng};
use rand::Rng;
use rigidity::weights::{
    NoObstacles, Obstacles, WeightParams, collision_factor, pair_weights, weighted_framework,
};
use rigidity::{
    Framework, PotentialParams, Vec3, lambda7_gradient_fixed, lambda7_gradient_weighted, smoothstep,
};

const H: f64 = 1e-6;

fn scalar_derivative(f: impl Fn(f64) -> f64, x: f64) -> f64 {
    (f(x + H) - f(x - H)) / (2.0 * H)
}

fn assert_close(label: &str, analytic: f64, numeric: f64) {
    let tol = 1e-6 * analytic.abs().max(numeric.abs()).max(1.0);
    assert!(
        (analytic - numeric).abs() <= tol,
        "{label}: analytic {analytic} vs finite difference {numeric}"
    );
}

#[test]
fn scalar_factors_match_finite_differences() {
    let params = WeightParams::default();
    let mut rng = rng(1);
    for _ in 0..400 {
        let x: f64 = rng.random_range(-0.2..1.2);
        assert_close(
            "smoothstep",
            smoothstep(x).1,
            scalar_derivative(|x| smoothstep(x).0, x),
        );
        let distance: f64 = rng.random_range(0.2..7.0);
        assert_close(
            "gamma_range",
            params.gamma_range(distance).1,
            scalar_derivative(|l| params.gamma_range(l).0, distance),
        );
        assert_close(
            "beta",
            params.beta(distance).1,
            scalar_derivative(|l| params.beta(l).0, distance),
        );
        let clearance: f64 = rng.random_range(0.5..2.0);
        assert_close(
            "clearance_factor",
            params.clearance_factor(clearance).1,
            scalar_derivative(|l| params.clearance_factor(l).0, clearance),
        );
    }
    // Exact ends: a link that is lost has exactly zero weight.
    assert_eq!(params.gamma_range(params.sensing_range), (0.0, 0.0));
    assert_eq!(params.gamma_range(params.sensing_fade_start).0, 1.0);
    assert_eq!(params.clearance_factor(params.min_clearance), (0.0, 0.0));
    assert_eq!(params.clearance_factor(params.safe_clearance).0, 1.0);
    assert_eq!(params.beta(params.formation_distance).0, 1.0);
}

/// Separate line-of-sight distances move γb and the sensing gate, and only those: the
/// collision factor keeps `min_clearance`/`safe_clearance`.
#[test]
fn line_of_sight_distances_shape_gamma_b_and_the_gate_only() {
    let paper = WeightParams::default();
    assert_eq!(paper.los_factor(0.8), paper.clearance_factor(0.8));
    let params = WeightParams {
        los_min_clearance: Some(0.3),
        los_safe_clearance: Some(0.8),
        ..WeightParams::default()
    };
    params.validate().unwrap();
    let mut rng = rng(11);
    for _ in 0..200 {
        let clearance: f64 = rng.random_range(0.2..1.0);
        assert_close(
            "los_factor",
            params.los_factor(clearance).1,
            scalar_derivative(|l| params.los_factor(l).0, clearance),
        );
    }
    assert_eq!(params.los_factor(0.3), (0.0, 0.0));
    assert_eq!(params.los_factor(0.8).0, 1.0);
    assert_eq!(params.clearance_factor(1.0), (0.0, 0.0));
    // 0.9 m: a clear line of sight, but a collision factor that is still fading.
    assert_eq!(params.los_factor(0.9), (1.0, 0.0));
    assert_eq!(params.clearance_factor(0.9).0, 0.0);
    assert!(params.link_sensed(4.0, Some(0.5)));
    assert!(!paper.link_sensed(4.0, Some(0.5)));
    assert!(!params.link_sensed(4.0, Some(0.3)));

    let mut crossed = WeightParams {
        los_min_clearance: Some(0.9),
        ..params
    };
    assert!(crossed.validate().is_err(), "los_min >= los_safe refused");
    crossed.los_min_clearance = Some(f64::NAN);
    assert!(crossed.validate().is_err(), "NaN refused");
}

#[test]
fn potential_derivative_matches_finite_differences() {
    let potential = PotentialParams::default();
    for lambda in [5.3, 6.0, 8.0, 15.0, 40.0] {
        assert_close(
            "potential",
            potential.derivative(lambda),
            scalar_derivative(|l| potential.value(l), lambda),
        );
    }
    // Below the floor the gain stays bounded and repulsive.
    let floor_gain = potential.derivative(potential.lambda_min + potential.gap_floor);
    assert_eq!(potential.derivative(potential.lambda_min - 3.0), floor_gain);
    assert!(floor_gain < 0.0 && floor_gain.is_finite());
}

#[test]
fn test_sphere_clearances_match_finite_differences() {
    let sphere = Sphere {
        centre: Vec3::new(0.3, -0.2, 0.1),
        radius: 0.7,
    };
    let mut rng = rng(2);
    for _ in 0..50 {
        let ends = random_positions(&mut rng, 2, 3.0);
        let c = sphere.segment_clearance(&ends[0], &ends[1]).unwrap();
        let numeric = numeric_gradient(&ends, H, |p| {
            sphere.segment_clearance(&p[0], &p[1]).unwrap().distance
        });
        let err = relative_max_error(&[c.gradient_a, c.gradient_b], &numeric);
        assert!(err < 1e-6, "segment clearance gradient error {err:e}");
    }
}

#[test]
fn fixed_weight_gradient_matches_finite_differences() {
    let mut rng = rng(3);
    let mut checked = 0;
    while checked < 20 {
        let n = rng.random_range(4..9);
        let positions = random_positions(&mut rng, n, 3.0);
        let weights: Vec<f64> = (0..n * (n - 1) / 2)
            .map(|_| rng.random_range(0.1..1.0))
            .collect();
        let pairs = rigidity::complete_graph(n);
        let framework = Framework::from_parts(positions.clone(), &pairs, Some(&weights)).unwrap();
        let spectrum = framework.spectrum();
        if !spectrum.lambda7_is_simple() {
            continue;
        }
        let analytic = lambda7_gradient_fixed(&framework, &spectrum.rigidity_eigenvector_blocks());
        let numeric = numeric_gradient(&positions, H, |p| {
            Framework::from_parts(p.to_vec(), &pairs, Some(&weights))
                .unwrap()
                .spectrum()
                .lambda7()
        });
        let err = relative_max_error(&analytic, &numeric);
        assert!(err < 1e-6, "n = {n}: relative error {err:e}");
        checked += 1;
    }
}

/// Six agents around an obstacle with pairs in every regime of the weights: inside the
/// range fade band, near the collision band, and with a line of sight grazing the sphere.
fn cluttered_placement(rng: &mut rand::rngs::StdRng) -> Vec<Vec3> {
    let base = [
        Vec3::new(-2.0, 0.0, 0.0),
        Vec3::new(2.0, 0.3, 0.0),
        Vec3::new(0.2, 2.3, 0.4),
        Vec3::new(0.1, -2.4, -0.3),
        Vec3::new(-0.9, 1.4, 2.2),
        Vec3::new(-0.2, 0.6, 3.2),
    ];
    base.iter()
        .map(|p| {
            p + Vec3::new(
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
            )
        })
        .collect()
}

fn sphere() -> Sphere {
    Sphere {
        centre: Vec3::new(0.0, 0.0, 0.0),
        radius: 0.6,
    }
}

#[test]
fn collision_factor_and_pair_weight_gradients_match_finite_differences() {
    for params in [
        WeightParams::default(),
        WeightParams {
            los_min_clearance: Some(0.4),
            los_safe_clearance: Some(1.1),
            ..WeightParams::default()
        },
    ] {
        check_pair_weight_gradients(&params);
    }
}

fn check_pair_weight_gradients(params: &WeightParams) {
    let params = *params;
    let obstacles = sphere();
    let mut rng = rng(4);
    let mut active_alpha = 0;
    for _ in 0..10 {
        let positions = cluttered_placement(&mut rng);
        for u in 0..positions.len() {
            let (_, analytic) = collision_factor(&params, &positions, &obstacles, u);
            let numeric = numeric_gradient(&positions, H, |p| {
                collision_factor(&params, p, &obstacles, u).0
            });
            let err = relative_max_error(&analytic, &numeric);
            assert!(err < 1e-5, "c_{u}: relative error {err:e}");
        }
        let pairs = pair_weights(&params, &positions, &obstacles);
        for (index, pair) in pairs.iter().enumerate() {
            if pair.factors.alpha > 0.0 && pair.factors.alpha < 1.0 {
                active_alpha += 1;
            }
            let numeric = numeric_gradient(&positions, H, |p| {
                pair_weights(&params, p, &obstacles)[index].weight
            });
            let err = relative_max_error(&pair.gradient, &numeric);
            assert!(err < 1e-5, "W_{}{}: relative error {err:e}", pair.u, pair.v);
        }
    }
    assert!(
        active_alpha > 0,
        "the placement must exercise the collision factor"
    );
}

#[test]
fn state_dependent_gradient_matches_finite_differences() {
    let params = WeightParams::default();
    let lambda7_of = |p: &[Vec3], obstacles: &dyn Obstacles| {
        let pairs = pair_weights(&params, p, obstacles);
        weighted_framework(p.to_vec(), &pairs)
            .unwrap()
            .spectrum()
            .lambda7()
    };
    let mut rng = rng(5);
    let mut checked = 0;
    for attempt in 0..40 {
        let positions = cluttered_placement(&mut rng);
        let obstacles: &dyn Obstacles = if attempt % 2 == 0 {
            &sphere()
        } else {
            &NoObstacles
        };
        let pairs = pair_weights(&params, &positions, obstacles);
        let spectrum = weighted_framework(positions.clone(), &pairs)
            .unwrap()
            .spectrum();
        if !spectrum.lambda7_is_simple() {
            continue;
        }
        let analytic =
            lambda7_gradient_weighted(&positions, &pairs, &spectrum.rigidity_eigenvector_blocks());
        let numeric = numeric_gradient(&positions, H, |p| lambda7_of(p, obstacles));
        let err = relative_max_error(&analytic, &numeric);
        assert!(err < 1e-5, "attempt {attempt}: relative error {err:e}");

        // The state-dependent terms matter here: dropping them must be visibly wrong.
        let fixed = lambda7_gradient_fixed(
            &weighted_framework(positions.clone(), &pairs).unwrap(),
            &spectrum.rigidity_eigenvector_blocks(),
        );
        assert!(relative_max_error(&fixed, &numeric) > 1e-3);
        checked += 1;
    }
    assert!(
        checked >= 10,
        "only {checked} placements had a simple lambda7"
    );
}
