//! Property test: a run directory whose CSVs were cut short or had a field replaced by
//! garbage (NaN, infinities, huge numbers, text, empty, an extra comma) is reported or
//! refused with the file's name; `swarm report`'s loading, summary and plots never panic
//! and never hang (a test that hangs times out the suite).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use proptest::prelude::*;

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper-six-quadrotors.toml"
);

/// One short run of the default scenario, made once.
fn good_run() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("good");
        let (scenario, _) =
            sim::load_checked(Path::new(CONFIG), &["duration=3".to_owned()]).unwrap();
        let stop = AtomicBool::new(false);
        sim::run(&scenario, &sim::RunOptions::quiet(&run, &stop)).unwrap();
        (dir, run)
    })
    .1
}

const FILES: [&str; 5] = [
    "rigidity.csv",
    "truth.csv",
    "agents.csv",
    "weights.csv",
    "events.csv",
];

const GARBAGE: [&str; 10] = [
    "nan", "inf", "-inf", "1e308", "-1e308", "", "abc", "1,2", "0", "-5",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Keep this share of the file's bytes.
    Cut(f64),
    /// Replace field `field` of row `row` (both taken modulo the file's size).
    Field {
        row: usize,
        field: usize,
        garbage: usize,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0.0f64..1.0).prop_map(Mutation::Cut),
        (any::<usize>(), any::<usize>(), 0..GARBAGE.len()).prop_map(|(row, field, garbage)| {
            Mutation::Field {
                row,
                field,
                garbage,
            }
        }),
    ]
}

fn apply(text: &str, mutation: &Mutation) -> String {
    match *mutation {
        Mutation::Cut(share) => {
            let mut end = (text.len() as f64 * share) as usize;
            while !text.is_char_boundary(end) {
                end -= 1;
            }
            text[..end].to_owned()
        }
        Mutation::Field {
            row,
            field,
            garbage,
        } => {
            let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
            let row = row % lines.len();
            let mut fields: Vec<String> = lines[row].split(',').map(str::to_owned).collect();
            let field = field % fields.len();
            fields[field] = GARBAGE[garbage].to_owned();
            lines[row] = fields.join(",");
            lines.join("\n") + "\n"
        }
    }
}

proptest! {
    // A fixed seed: the same cases on every run and every machine (reproducible CI).
    #![proptest_config(ProptestConfig { rng_seed: proptest::test_runner::RngSeed::Fixed(1), ..ProptestConfig::with_cases(24) })]

    #[test]
    fn a_damaged_run_directory_is_reported_or_refused_by_name(
        file in 0..FILES.len(),
        mutation in mutation(),
        without_summary in any::<bool>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        for entry in std::fs::read_dir(good_run()).unwrap() {
            let entry = entry.unwrap();
            if entry.file_type().unwrap().is_file() {
                std::fs::copy(entry.path(), dir.path().join(entry.file_name())).unwrap();
            }
        }
        if without_summary {
            std::fs::remove_file(dir.path().join("summary.json")).unwrap();
        }
        let path = dir.path().join(FILES[file]);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, apply(&text, &mutation)).unwrap();
        match report::report(dir.path()) {
            Ok(summary) => prop_assert!(summary.duration_s.is_finite()),
            Err(e) => {
                let message = e.to_string();
                prop_assert!(
                    FILES.iter().any(|f| message.contains(f)),
                    "refusal names no file: {message}"
                );
            }
        }
    }
}
