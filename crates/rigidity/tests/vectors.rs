//! λ7, λ8, rank, verdict and gradient against two sets of precomputed vectors: the
//! project's shared set and an independent numpy set (scripts/gen_rigidity_vectors.py).

mod common;

use common::relative_max_error;
use rigidity::{Framework, Vec3, lambda7_gradient_fixed};
use serde_json::Value;

const RELATIVE_TOLERANCE: f64 = 1e-7;

fn check_file(path: &str) -> usize {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let doc: Value = serde_json::from_str(&text).unwrap();
    let cases = doc["cases"].as_array().unwrap();
    assert!(cases.len() >= 50, "{path}: expected the full set");
    for (k, case) in cases.iter().enumerate() {
        check_case(&format!("{path} case {k} ({})", case["kind"]), case);
    }
    cases.len()
}

fn vec3s(v: &Value) -> Vec<Vec3> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let c: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            Vec3::new(c[0], c[1], c[2])
        })
        .collect()
}

fn check_case(label: &str, case: &Value) {
    let positions = vec3s(&case["positions"]);
    let pairs: Vec<[usize; 2]> = serde_json::from_value(case["edges"].clone()).unwrap();
    let weights: Vec<f64> = serde_json::from_value(case["weights"].clone()).unwrap();
    let expected = &case["expected"];
    let framework = Framework::from_parts(positions, &pairs, Some(&weights)).unwrap();
    let spectrum = framework.spectrum();
    let scale = spectrum.lambda_max().max(1.0);
    // Relative to the value, with a floor at rounding level of the whole spectrum for
    // eigenvalues that are zero in exact arithmetic.
    let close = |actual: f64, expected: f64| {
        (actual - expected).abs() <= RELATIVE_TOLERANCE * expected.abs() + 1e-10 * scale
    };

    let l7 = expected["lambda7"].as_f64().unwrap();
    assert!(
        close(spectrum.lambda7(), l7),
        "{label}: lambda7 {} vs {l7}",
        spectrum.lambda7()
    );
    // The recorder's eigenvalues-only path gives the same λ7 and λ8.
    let eigenvalues = framework.eigenvalues();
    assert!(
        close(eigenvalues[6], l7),
        "{label}: eigenvalues()[6] {} vs {l7}",
        eigenvalues[6]
    );
    match expected["lambda8"].as_f64() {
        Some(l8) => {
            let got = spectrum.lambda8().unwrap();
            assert!(close(got, l8), "{label}: lambda8 {got} vs {l8}");
            assert!(
                close(eigenvalues[7], l8),
                "{label}: eigenvalues()[7] {} vs {l8}",
                eigenvalues[7]
            );
        }
        None => assert!(
            spectrum.lambda8().is_none(),
            "{label}: lambda8 should not exist"
        ),
    }
    assert_eq!(
        spectrum.rank() as u64,
        expected["rank"].as_u64().unwrap(),
        "{label}: rank"
    );
    assert_eq!(
        spectrum.is_infinitesimally_rigid(),
        expected["infinitesimally_rigid"].as_bool().unwrap(),
        "{label}: verdict"
    );
    match expected["gradient"].is_null() {
        true => assert!(
            !spectrum.lambda7_is_simple(),
            "{label}: lambda7 should not be simple"
        ),
        false => {
            assert!(
                spectrum.lambda7_is_simple(),
                "{label}: lambda7 should be simple"
            );
            let want = vec3s(&expected["gradient"]);
            let got = lambda7_gradient_fixed(&framework, &spectrum.rigidity_eigenvector_blocks());
            let err = relative_max_error(&got, &want);
            assert!(
                err <= RELATIVE_TOLERANCE,
                "{label}: gradient relative error {err:e}"
            );
        }
    }
}

#[test]
fn shared_vectors() {
    let n = check_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/shared_rigidity_vectors.json"
    ));
    assert_eq!(n, 60);
}

#[test]
fn independent_numpy_vectors() {
    let n = check_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/independent_rigidity_vectors.json"
    ));
    assert_eq!(n, 60);
}
