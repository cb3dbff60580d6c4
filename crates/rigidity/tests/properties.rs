//! Properties of the symmetric rigidity matrix, its spectrum and its null space.

use nalgebra::{DVector, Rotation3, Unit};
use proptest::prelude::*;
use rigidity::{Edge, Framework, Vec3, from_blocks, null_space_basis, null_space_projector};

fn position() -> impl Strategy<Value = Vec3> {
    (-4.0..4.0, -4.0..4.0, -4.0..4.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A connected graph on n agents: a random spanning tree plus random extra edges, each
/// with a positive weight.
fn connected_framework() -> impl Strategy<Value = Framework> {
    (4usize..9)
        .prop_flat_map(|n| {
            let tree = proptest::collection::vec(any::<prop::sample::Index>(), n - 1);
            let extra = proptest::collection::vec((0..n, 0..n), 0..2 * n);
            let weights = proptest::collection::vec(0.05..2.0, n * (n - 1) / 2);
            (
                proptest::collection::vec(position(), n),
                tree,
                extra,
                weights,
            )
        })
        .prop_map(|(positions, tree, extra, weights)| {
            let mut pairs: Vec<(usize, usize)> = tree
                .iter()
                .enumerate()
                .map(|(k, parent)| (parent.index(k + 1), k + 1))
                .collect();
            for (a, b) in extra {
                let key = (a.min(b), a.max(b));
                if a != b && !pairs.iter().any(|&(i, j)| (i.min(j), i.max(j)) == key) {
                    pairs.push(key);
                }
            }
            let edges = pairs
                .iter()
                .zip(&weights)
                .map(|(&(i, j), &weight)| Edge { i, j, weight })
                .collect();
            Framework::new(positions, edges).unwrap()
        })
}

fn transformed(framework: &Framework, map: impl Fn(&Vec3) -> Vec3) -> Framework {
    Framework::new(
        framework.positions().iter().map(map).collect(),
        framework.edges().to_vec(),
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn first_six_eigenvalues_vanish(framework in connected_framework()) {
        let spectrum = framework.spectrum();
        let scale = spectrum.lambda_max().max(1.0);
        for (k, &lambda) in spectrum.eigenvalues()[..6].iter().enumerate() {
            prop_assert!(lambda.abs() <= 1e-10 * scale, "lambda{} = {lambda}", k + 1);
        }
    }

    #[test]
    fn lambda7_is_invariant_under_rigid_motion(
        framework in connected_framework(),
        axis in position(),
        angle in -3.1..3.1f64,
        shift in position(),
    ) {
        prop_assume!(axis.norm() > 1e-3);
        let rotation = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
        let moved = transformed(&framework, |p| rotation * p + shift);
        let (before, after) = (framework.spectrum(), moved.spectrum());
        let scale = before.lambda_max().max(1.0);
        prop_assert!((before.lambda7() - after.lambda7()).abs() <= 1e-9 * scale);
    }

    #[test]
    fn lambda7_scales_with_the_square_of_distance(
        framework in connected_framework(),
        scale in 0.1..10.0f64,
    ) {
        let scaled = transformed(&framework, |p| scale * p);
        let (before, after) = (framework.spectrum(), scaled.spectrum());
        let tol = 1e-9 * after.lambda_max().max(1.0);
        prop_assert!((after.lambda7() - scale * scale * before.lambda7()).abs() <= tol);
    }

    #[test]
    fn null_space_columns_are_in_the_kernel(
        framework in connected_framework(),
        reference in position(),
    ) {
        let t = null_space_basis(framework.positions(), &reference);
        let matrix = framework.symmetric_rigidity_matrix();
        let scale = framework.spectrum().lambda_max().max(1.0);
        for column in t.column_iter() {
            let image = &matrix * column;
            prop_assert!(image.amax() <= 1e-10 * scale * column.amax().max(1.0));
            // The distributed block product gives the same image.
            let blocks = rigidity::to_blocks(&column.into_owned());
            let distributed = from_blocks(&framework.apply(&blocks));
            prop_assert!((distributed - image).amax() <= 1e-10 * scale * column.amax().max(1.0));
        }
    }

    #[test]
    fn projector_is_an_orthogonal_projection(
        positions in proptest::collection::vec(position(), 3..9),
        reference in position(),
    ) {
        let t = null_space_basis(&positions, &reference);
        let projector = null_space_projector(&t).expect("random points are not collinear");
        prop_assert!((&projector * &projector - &projector).amax() <= 1e-9);
        prop_assert!((projector.transpose() - &projector).amax() <= 1e-9);
        prop_assert!((&projector * &t - &t).amax() <= 1e-8 * t.amax().max(1.0));
        prop_assert!((projector.trace() - 6.0).abs() <= 1e-9);
    }

    #[test]
    fn block_product_equals_the_matrix_product(
        framework in connected_framework(),
        seed in proptest::collection::vec(-1.0..1.0f64, 27),
    ) {
        let x = DVector::from_iterator(3 * framework.n(), seed.iter().cycle().copied().take(3 * framework.n()));
        let dense = framework.symmetric_rigidity_matrix() * &x;
        let distributed = from_blocks(&framework.apply(&rigidity::to_blocks(&x)));
        prop_assert!((dense - distributed).amax() <= 1e-10 * framework.spectrum().lambda_max().max(1.0));
    }
}

#[test]
fn rigidity_matrix_product_equals_the_block_assembly() {
    let positions = vec![
        Vec3::new(0.1, 0.0, 0.3),
        Vec3::new(2.0, 0.5, 0.0),
        Vec3::new(0.3, 1.7, 0.2),
        Vec3::new(0.4, 0.6, 2.1),
        Vec3::new(1.2, 1.1, 1.3),
    ];
    let framework = Framework::complete(positions, 1.0).unwrap();
    let weights: Vec<f64> = (0..10).map(|k| 0.1 + 0.09 * k as f64).collect();
    let framework = Framework::from_parts(
        framework.positions().to_vec(),
        &rigidity::complete_graph(5),
        Some(&weights),
    )
    .unwrap();
    let r = framework.rigidity_matrix();
    let w = nalgebra::DMatrix::from_diagonal(&DVector::from_vec(weights));
    let expected = r.transpose() * w * &r;
    assert!((expected - framework.symmetric_rigidity_matrix()).amax() < 1e-12);
}

#[test]
fn collinear_points_have_no_projector() {
    let positions: Vec<Vec3> = (0..5)
        .map(|k| Vec3::new(k as f64, 2.0 * k as f64, 1.0))
        .collect();
    assert!(null_space_projector(&null_space_basis(&positions, &Vec3::zeros())).is_none());
}
