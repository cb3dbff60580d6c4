//! `swarm rigidity` as a user runs it: a real process, JSON in, JSON out, status codes.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn swarm_rigidity(stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .arg("rigidity")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

const TETRA: &str = "[[0,0,0],[1,0,0],[0,1,0],[0,0,1]]";

#[track_caller]
fn assert_refused(input: &str, needle: &str) {
    let out = swarm_rigidity(input);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "input {input}: stderr {stderr}");
    assert!(out.stdout.is_empty(), "nothing on stdout for bad input");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(
        stderr.to_lowercase().contains(&needle.to_lowercase()),
        "input {input}: expected {needle:?} in {stderr:?}"
    );
    assert!(!stderr.contains("panicked"));
}

#[test]
fn bad_inputs_exit_2_with_one_clear_line() {
    let cases: Vec<(String, &str)> = vec![
        (
            r#"{"positions": [[0,0,0],[1,0,0]]}"#.to_owned(),
            "needs at least 3 agents for lambda7 to exist, got 2",
        ),
        (
            r#"{"positions": [[0,0,0],[1,0,0],[0,1,NaN]]}"#.to_owned(),
            "invalid framework JSON",
        ),
        (
            r#"{"positions": [[0,0,0],[1,0,0],[0,1,1e999]]}"#.to_owned(),
            "number out of range",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "edges": [[0,1],[0,4]]}}"#),
            "edge 1 (0, 4): agent index 4 is out of range for 4 agents",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "edges": [[0,1],[2,2]]}}"#),
            "edge 1 (2, 2) is a self-loop",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "edges": [[0,1],[1,0]]}}"#),
            "edge 1 (1, 0) duplicates edge 0",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "edges": [[0,1],[1,2]], "weights": [1, -0.5]}}"#),
            "weight of edge 1 is -0.5",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "edges": [[0,1],[1,2]], "weights": [1]}}"#),
            "1 weights given for 2 edges",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "edges": [[0,-1]]}}"#),
            "invalid value: integer `-1`",
        ),
        (
            format!(r#"{{"positions": {TETRA}, "weight": [1]}}"#),
            "unknown field `weight`",
        ),
        (
            r#"{"positions": [[0,0,0],[1,0,0],[0,1]]}"#.to_owned(),
            "expected an array of length 3",
        ),
        (r#"{"positions": [[0,0,0],"#.to_owned(), "EOF while parsing"),
        ("".to_owned(), "EOF while parsing"),
        // Numbers whose squares overflow are refused, not answered with null eigenvalues.
        (
            r#"{"positions": [[1e200,0,0],[0,1,0],[0,0,1],[1,1,1]]}"#.to_owned(),
            "positions[0] = [1e200, 0.0, 0.0]: coordinates must be finite and within",
        ),
        (
            format!(
                r#"{{"positions": {TETRA}, "weights": [1e308,1e308,1e308,1e308,1e308,1e308]}}"#
            ),
            "the weighted rigidity matrix overflows",
        ),
    ];
    for (input, needle) in &cases {
        assert_refused(input, needle);
    }
    // A team too large is refused at once, not decomposed for minutes without a word.
    let many: Vec<String> = (0..401)
        .map(|i| format!("[{i},{},{}]", i * i % 7, i % 3))
        .collect();
    assert_refused(
        &format!(r#"{{"positions": [{}]}}"#, many.join(",")),
        "401 positions: at most 400 agents",
    );
}

#[test]
fn missing_file_exits_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["rigidity", "/nonexistent/framework.json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("cannot read /nonexistent/framework.json")
    );
}

#[test]
fn complete_graph_and_unit_weights_are_the_defaults() {
    let explicit = swarm_rigidity(&format!(
        r#"{{"positions": {TETRA}, "edges": [[0,1],[0,2],[0,3],[1,2],[1,3],[2,3]], "weights": [1,1,1,1,1,1]}}"#
    ));
    let defaulted = swarm_rigidity(&format!(r#"{{"positions": {TETRA}}}"#));
    assert!(explicit.status.success() && defaulted.status.success());
    assert_eq!(explicit.stdout, defaulted.stdout);
}

/// The report of one case of the shared vectors, through the binary.
#[test]
fn report_matches_the_shared_vectors() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/independent_rigidity_vectors.json"
    ))
    .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let mut with_gradient = 0;
    for case in doc["cases"].as_array().unwrap() {
        let input = serde_json::json!({
            "positions": case["positions"], "edges": case["edges"], "weights": case["weights"],
        });
        let out = swarm_rigidity(&input.to_string());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let report: Value = serde_json::from_slice(&out.stdout).unwrap();
        let expected = &case["expected"];
        let n = case["positions"].as_array().unwrap().len();
        assert_eq!(report["n"].as_u64().unwrap() as usize, n);
        assert_eq!(report["eigenvalues"].as_array().unwrap().len(), 3 * n);
        assert_eq!(report["rank"], expected["rank"]);
        assert_eq!(
            report["infinitesimally_rigid"],
            expected["infinitesimally_rigid"]
        );
        let scale = report["eigenvalues"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .as_f64()
            .unwrap()
            .max(1.0);
        for key in ["lambda7", "lambda8"] {
            let (got, want) = (
                report[key].as_f64().unwrap(),
                expected[key].as_f64().unwrap(),
            );
            assert!(
                (got - want).abs() <= 1e-7 * want.abs() + 1e-10 * scale,
                "{key}: {got} vs {want}"
            );
        }
        assert_eq!(report["gradient"].is_null(), expected["gradient"].is_null());
        if let Some(rows) = expected["gradient"].as_array() {
            with_gradient += 1;
            let flat = |v: &Value| -> Vec<f64> {
                v.as_array()
                    .unwrap()
                    .iter()
                    .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
                    .collect()
            };
            let (got, want) = (flat(&report["gradient"]), flat(&Value::Array(rows.clone())));
            let scale = want.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-7 * scale, "gradient {g} vs {w}");
            }
        }
    }
    assert!(with_gradient >= 20);
}

#[test]
fn help_explains_the_format() {
    let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["rigidity", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for key in [
        "positions",
        "edges",
        "weights",
        "lambda7",
        "gradient",
        "status 2",
    ] {
        assert!(help.contains(key), "--help lacks {key}");
    }
}

mod garbage {
    use proptest::prelude::*;

    fn number() -> impl Strategy<Value = String> {
        prop_oneof![
            4 => (-10.0f64..10.0).prop_map(|x| format!("{x}")),
            1 => prop::sample::select(vec![
                "1e308", "-1e308", "1e400", "NaN", "null", "\"x\"", "[]", "{}", "0", "-0",
            ])
            .prop_map(str::to_owned),
        ]
    }

    fn point() -> impl Strategy<Value = String> {
        prop_oneof![
            6 => proptest::collection::vec(number(), 3).prop_map(|v| format!("[{}]", v.join(","))),
            1 => proptest::collection::vec(number(), 0..5).prop_map(|v| format!("[{}]", v.join(","))),
        ]
    }

    /// JSON-ish framework documents: good ones, wrong shapes, bad numbers, bad indices,
    /// unknown keys, and plain text.
    fn document() -> impl Strategy<Value = String> {
        let positions = proptest::collection::vec(point(), 0..8)
            .prop_map(|p| format!("\"positions\": [{}]", p.join(",")));
        let edges = proptest::collection::vec((0i64..10, -1i64..10), 0..12).prop_map(|e| {
            let pairs: Vec<String> = e.iter().map(|(a, b)| format!("[{a},{b}]")).collect();
            format!("\"edges\": [{}]", pairs.join(","))
        });
        let weights = proptest::collection::vec(number(), 0..12)
            .prop_map(|w| format!("\"weights\": [{}]", w.join(",")));
        prop_oneof![
            8 => (positions, proptest::option::of(edges), proptest::option::of(weights), any::<bool>())
                .prop_map(|(p, e, w, extra)| {
                    let mut parts = vec![p];
                    parts.extend(e);
                    parts.extend(w);
                    if extra {
                        parts.push("\"colour\": 1".to_owned());
                    }
                    format!("{{{}}}", parts.join(","))
                }),
            1 => "[ -~]{0,40}",
        ]
    }

    proptest! {
        // A fixed seed: the same cases on every run and every machine (reproducible CI).
    #![proptest_config(ProptestConfig { rng_seed: proptest::test_runner::RngSeed::Fixed(1), ..ProptestConfig::with_cases(64) })]

        /// Whatever JSON comes in, `swarm rigidity` answers (status 0) or refuses it with
        /// one line (status 2); it never panics (101).
        #[test]
        fn any_document_is_answered_or_refused_in_one_line(doc in document()) {
            let out = super::swarm_rigidity(&doc);
            let stderr = String::from_utf8_lossy(&out.stderr);
            match out.status.code() {
                Some(0) => prop_assert!(serde_json::from_slice::<serde_json::Value>(&out.stdout).is_ok()),
                Some(2) => prop_assert_eq!(stderr.trim_end().lines().count(), 1, "{}", stderr),
                other => prop_assert!(false, "status {:?} for {}: {}", other, doc, stderr),
            }
        }
    }
}
