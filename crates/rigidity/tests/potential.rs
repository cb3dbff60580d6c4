//! The potential's two shapes: derivative against central finite differences, the safe
//! shape C¹ at λsafe with no force above it, both unbounded towards λmin.

use rigidity::{PotentialParams, PotentialShape};

fn params(shape: PotentialShape) -> PotentialParams {
    PotentialParams {
        lambda_min: 5.0,
        gain: 3.0,
        gap_floor: 0.25,
        shape,
        lambda_safe: 9.0,
    }
}

fn finite_difference(p: &PotentialParams, lambda: f64) -> f64 {
    let h = 1e-6;
    (p.value(lambda + h) - p.value(lambda - h)) / (2.0 * h)
}

#[test]
fn the_derivative_matches_finite_differences_for_both_shapes() {
    for shape in [PotentialShape::Inverse, PotentialShape::Safe] {
        let p = params(shape);
        // Above the clamp (λ > λmin + gap_floor), away from the kink of the clamp.
        for lambda in [5.3, 5.8, 6.5, 7.9, 8.7, 8.99, 9.5, 12.0, 40.0] {
            let (analytic, numeric) = (p.derivative(lambda), finite_difference(&p, lambda));
            assert!(
                (analytic - numeric).abs() <= 1e-6 * (1.0 + analytic.abs()),
                "{shape:?} at {lambda}: {analytic} vs {numeric}"
            );
        }
    }
}

#[test]
fn the_safe_shape_lets_go_at_lambda_safe_and_is_c1_there() {
    let p = params(PotentialShape::Safe);
    for lambda in [9.0, 9.001, 10.0, 100.0] {
        assert_eq!(p.value(lambda), 0.0);
        assert_eq!(p.derivative(lambda), 0.0);
    }
    // Approaching λsafe from below, V → 0 quadratically and V' → 0 linearly: C¹.
    let mut previous = f64::INFINITY;
    for eps in [1e-1, 1e-2, 1e-3, 1e-4] {
        let d = p.derivative(9.0 - eps);
        assert!(d < 0.0, "repulsive below lambda_safe");
        assert!(d.abs() < 3.0 * eps, "V'(λs − {eps}) = {d}");
        assert!(p.value(9.0 - eps) < eps * eps, "V(λs − {eps})");
        assert!(d.abs() < previous);
        previous = d.abs();
    }
}

#[test]
fn both_shapes_are_unbounded_towards_lambda_min_and_clamped_below_the_floor() {
    for shape in [PotentialShape::Inverse, PotentialShape::Safe] {
        let p = params(shape);
        let near = p.derivative(5.0 + 0.25 + 1e-9);
        let far = p.derivative(7.0);
        assert!(
            near < 0.0 && near.abs() > 10.0 * far.abs(),
            "{shape:?}: {near} vs {far}"
        );
        // Below λmin + gap_floor the gain holds at its floor value (bounded, repulsive).
        assert_eq!(p.derivative(4.0), p.derivative(5.25));
        assert!(p.derivative(4.0).is_finite() && p.derivative(4.0) < 0.0);
    }
    // The safe shape is the inverse one times h(2g + h)/(λsafe − λmin): near λmin (h →
    // λsafe − λmin) it pushes (λsafe − λmin) times as hard, at λsafe not at all.
    for lambda in [5.26, 6.0, 8.0] {
        let (inverse, safe) = (
            params(PotentialShape::Inverse).derivative(lambda),
            params(PotentialShape::Safe).derivative(lambda),
        );
        let (g, h) = (lambda - 5.0, 9.0 - lambda);
        let ratio = h * (2.0 * g + h) / 4.0;
        assert!(
            (safe / inverse - ratio).abs() < 1e-12,
            "{lambda}: {safe} vs {inverse}"
        );
    }
}

#[test]
fn a_safe_level_at_or_below_lambda_min_is_refused() {
    let mut p = params(PotentialShape::Safe);
    p.lambda_safe = 5.0;
    let error = p.validate().unwrap_err().to_string();
    assert!(error.contains("lambda_safe = 5"), "{error}");
    p.shape = PotentialShape::Inverse;
    assert!(
        p.validate().is_ok(),
        "the inverse shape ignores lambda_safe"
    );
    p.shape = PotentialShape::Safe;
    p.lambda_safe = 9.0;
    assert!(p.validate().is_ok());
    assert_eq!(p.margin(), Some(4.0));
}
