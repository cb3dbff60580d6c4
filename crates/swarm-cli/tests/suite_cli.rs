//! `swarm generate` and `swarm batch DIR` as a user runs them.

use std::process::Command;

fn swarm(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .output()
        .expect("spawn swarm")
}

fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A small suite end to end: every generated file passes `swarm check`; the suite's
/// summary counts agree with its rows, the page links every run's report, and a sound
/// run keeps only its page and small files.
#[test]
fn a_generated_suite_runs_and_its_files_agree() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = dir.path().join("scenarios");
    let out = swarm(&[
        "generate",
        "--out",
        scenarios.to_str().unwrap(),
        "--sizes",
        "6,8",
        "--motions",
        "east,push_teammate",
        "--seeds",
        "1",
        "--duration",
        "4",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let files: Vec<_> = std::fs::read_dir(&scenarios)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 4, "{files:?}");
    for f in &files {
        let check = swarm(&["check", f.to_str().unwrap()]);
        assert!(check.status.success(), "{}: {}", f.display(), text(&check));
        assert!(
            text(&check).contains("levels         barrier_margin"),
            "{}",
            text(&check)
        );
    }
    let suite = dir.path().join("suite");
    let out = swarm(&[
        "batch",
        scenarios.to_str().unwrap(),
        "--jobs",
        "2",
        "--out",
        suite.to_str().unwrap(),
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(suite.join("suite_summary.json")).unwrap())
            .unwrap();
    let rows = summary["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    let sound = rows.iter().filter(|r| r["status"] == "sound").count();
    assert_eq!(summary["sound"], sound, "{summary}");
    assert_eq!(
        out.status.code(),
        Some(if sound == 4 { 0 } else { 5 }),
        "{}",
        text(&out)
    );
    let page = std::fs::read_to_string(suite.join("suite.html")).unwrap();
    for r in rows {
        let name = r["name"].as_str().unwrap();
        let report = r["report"].as_str().unwrap();
        assert!(page.contains(report), "{name} not linked");
        assert!(suite.join(report).is_file(), "{report}");
        if r["status"] == "sound" {
            let run = suite.join("runs").join(name);
            assert!(!run.join("run.mcap").exists() && !run.join("truth.csv").exists());
            assert!(run.join("summary.json").is_file());
        }
    }
    let csv = std::fs::read_to_string(suite.join("suite.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    // A suite carries its own seeds.
    let again = swarm(&["batch", scenarios.to_str().unwrap(), "--seeds", "1..2"]);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again));
}

/// Bad generator flags are refused by name, before anything is written.
#[test]
fn generate_refuses_bad_flags() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("s");
    for (flags, needle) in [
        (vec!["--motions", "sideways"], "sideways"),
        (vec!["--seeds", "0"], "--seeds"),
        (vec!["--duration=0"], "--duration"),
        (vec!["--families", "cube"], "cube"),
    ] {
        let mut args = vec!["generate", "--out", out_dir.to_str().unwrap()];
        args.extend(&flags);
        let out = swarm(&args);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {}", text(&out));
        assert!(text(&out).contains(needle), "{flags:?}: {}", text(&out));
        assert!(!out_dir.exists(), "{flags:?} wrote files");
    }
}

/// Ctrl-C in a batch: the run in flight says stopped, the seeds never started are listed
/// as such, and the printed line and `batch_summary.json` count the same.
#[test]
fn an_interrupted_batch_counts_every_seed_once() {
    use std::time::{Duration, Instant};
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("batch");
    let child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args([
            "batch",
            config,
            "--seeds",
            "1..4",
            "--jobs",
            "1",
            "--set",
            "duration=100000",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn swarm batch");
    // Once the first run writes its files, interrupt.
    let deadline = Instant::now() + Duration::from_secs(60);
    while !out.join("runs/seed-1/rigidity.csv").exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill(2) on the PID of the child this test spawned and still owns.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("batch_summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["seeds"], 4);
    assert_eq!(summary["runs"], 1, "{summary}");
    assert_eq!(summary["stopped"], 1);
    assert_eq!(summary["stopped_seeds"], serde_json::json!([1]));
    assert_eq!(summary["unsound"], 0);
    assert_eq!(summary["unsound_seeds"], serde_json::json!([]));
    assert_eq!(summary["not_started"], 3);
    assert_eq!(summary["not_started_seeds"], serde_json::json!([2, 3, 4]));
    assert!(
        stdout.contains("0 of 4 runs sound")
            && stdout.contains("stopped 1")
            && stdout.contains("not started 3"),
        "{stdout}"
    );
    assert_eq!(output.status.code(), Some(5), "{stdout}");
}
