//! `swarm check` and `swarm sim` as a user runs them.

use std::process::Command;

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper-six-quadrotors.toml"
);

fn swarm(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .output()
        .expect("spawn swarm")
}

/// The paper's law with a potential too weak to hold the team against the operators:
/// rigidity is lost in the open field within 30 s.
const WEAK_POTENTIAL: [&str; 6] = [
    "--duration",
    "30",
    "--set",
    "controller.law=gradient",
    "--set",
    "potential.gain=0.01",
];

/// `swarm ARGS --out OUT`.
fn swarm_out(args: &[&str], out: &std::path::Path) -> std::process::Output {
    swarm(&[args, &["--out", out.to_str().unwrap()]].concat())
}

/// Fails the test with swarm's stderr unless it exited 0.
fn assert_succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Fails the test unless swarm exited with `code` and its stderr says `needle`.
fn assert_exit(out: &std::process::Output, code: i32, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{stderr}");
    assert!(stderr.contains(needle), "{needle:?} not in {stderr}");
}

fn read_json(path: impl AsRef<std::path::Path>) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn check_prints_the_start_figures() {
    let out = swarm(&["check", CONFIG]);
    assert_succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    for key in ["start lambda7", "start lambda8", "start edges"] {
        assert!(text.contains(key), "{key} missing from {text}");
    }
    // The potential shapes only the gradient law: the barrier law's summary leaves it out.
    assert!(text.contains("controller     barrier") && !text.contains("potential "));
    let out = swarm(&["check", CONFIG, "--set", "controller.law=gradient"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("potential      inverse") && text.contains("controller     gradient"));
}

#[test]
fn check_says_when_the_warm_up_ends() {
    let out = swarm(&["check", CONFIG]);
    assert_succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("warm-up"))
        .unwrap_or_else(|| panic!("no warm-up line in {text}"));
    assert!(
        line.contains("at least 2 s")
            && line.contains("within 5 % of lambda7_hat")
            && line.contains("at most 10 s")
            && line.contains("expected after"),
        "{line}"
    );
    let out = swarm(&["check", CONFIG, "--set", "controller.warmup_tolerance=0"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("warm-up        commands held at zero for 2 s\n"),
        "{text}"
    );
    let out = swarm(&["check", CONFIG, "--set", "controller.warmup_tolerance=-0.1"]);
    assert_exit(&out, 2, "controller.warmup_tolerance = -0.1");
    let out = swarm(&["check", CONFIG, "--set", "controller.warmup_cap=nan"]);
    assert_exit(&out, 2, "controller.warmup_cap");
}

#[test]
fn check_refuses_the_math_md_gain_failure_naming_key_and_value() {
    let out = swarm(&[
        "check",
        CONFIG,
        "--set",
        "estimator.mode=paper",
        "--set",
        "estimator.paper.k1=3",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("estimator.paper.k1 = 3") && stderr.contains("k1*mu_min(T'T)"),
        "{stderr}"
    );
}

#[test]
fn check_refuses_unknown_keys_and_bad_files() {
    let out = swarm(&["check", CONFIG, "--set", "estimator.k9=1"]);
    assert_exit(&out, 2, "estimator.k9");
    let out = swarm(&["check", "/nonexistent.toml"]);
    assert_exit(&out, 2, "cannot read /nonexistent.toml");
    // The reason once, not again as the error's source.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("os error").count(), 1, "{stderr}");
}

#[test]
fn sim_writes_the_run_directory_and_a_human_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out = swarm_out(&["sim", CONFIG, "--duration", "4", "--seed", "3"], &out_dir);
    assert_succeeded(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("completed: 4 s simulated"), "{stdout}");
    let summary = read_json(out_dir.join("summary.json"));
    assert_eq!(summary["seed"], 3);
    assert_eq!(summary["duration_s"], 4.0);
    for key in [
        "lambda7_min",
        "lambda7_below_min_fraction",
        "lambda_gap_min",
        "e_lambda_mean",
        "e_lambda_rel_mean",
        "e_lambda_rel_p95",
        "e_lambda_converged_s",
        "position_error_mean",
        "position_error_max",
        "tracking_error_mean",
        "tracking_error_max",
        "min_pair_distance",
        "collisions",
        "edges_min",
        "edges_max",
        "edge_losses",
        "edge_gains",
        "duration_s",
        "wall_s",
        "realtime_factor",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    let csv = std::fs::read_to_string(out_dir.join("rigidity.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with(
            "t_s,lambda7,lambda8,lambda_gap,edges,e_lambda,e_lambda_rel,lambda7_hat_0"
        )
    );
    assert_eq!(csv.lines().count(), 1 + 4 * 50, "50 Hz for 4 s");
    let config = std::fs::read_to_string(out_dir.join("config.toml")).unwrap();
    assert!(
        config.contains("seed = 3"),
        "resolved config records the override"
    );
}

#[test]
fn sim_help_documents_the_flags() {
    let out = swarm(&["sim", "--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--duration",
        "--seed",
        "--out",
        "--set",
        "summary.json",
        "rigidity.csv",
    ] {
        assert!(help.contains(flag), "sim --help lacks {flag}");
    }
}

#[test]
fn report_rebuilds_plots_and_refuses_a_bad_directory() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    assert!(
        swarm_out(&["sim", CONFIG, "--duration", "3",], &run)
            .status
            .success()
    );
    for name in [
        "fig8_lambda7.png",
        "fig9_weights.svg",
        "trajectories_top.png",
        "run.mcap",
        "meta.json",
    ] {
        assert!(
            run.join(name).is_file(),
            "{name} written at the end of the run"
        );
    }
    let out = swarm(&["report", run.to_str().unwrap()]);
    assert_succeeded(&out);
    assert!(run.join("summary_recomputed.json").is_file());
    assert!(String::from_utf8_lossy(&out.stdout).contains("lambda7 min"));
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = swarm(&["report", empty.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("config.toml") && stderr.contains("missing"),
        "{stderr}"
    );
}

/// A reader that closed the pipe (`swarm check … | head -1`) ends the command quietly with
/// status 0; a full disk (`> /dev/full`) is status 1 with one line on stderr. Neither
/// panics (status 101).
#[test]
fn output_to_a_closed_pipe_or_a_full_disk_is_an_error_not_a_panic() {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let check_into = |stdout: std::process::Stdio| {
        Command::new(env!("CARGO_BIN_EXE_swarm"))
            .args(["check", CONFIG])
            .stdout(stdout)
            .output()
            .expect("spawn swarm")
    };
    let closed = check_into(writer.into());
    let stderr = String::from_utf8_lossy(&closed.stderr);
    assert_eq!(closed.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let out = check_into(full.into());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("cannot write to stdout") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

/// An existing non-empty `--out` is refused (status 2, the directory named); `--force`
/// replaces an earlier run (no stale file survives) but never empties a directory that is
/// not a run directory.
#[test]
fn an_existing_out_directory_is_refused_unless_forced_and_a_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let sim = |extra: &[&str]| {
        let mut args = vec![
            "sim",
            CONFIG,
            "--duration",
            "3",
            "--out",
            run.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        swarm(&args)
    };
    assert!(sim(&[]).status.success());
    let stale = run.join("stale.txt");
    std::fs::write(&stale, "from an earlier run").unwrap();
    let refused = sim(&[]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("not empty") && stderr.contains("--force"),
        "{stderr}"
    );
    assert!(stale.is_file(), "nothing touched when refused");
    let forced = sim(&["--force"]);
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    assert!(!stale.exists(), "the earlier run's files are gone");
    assert!(run.join("summary.json").is_file());

    let other = dir.path().join("photos");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("holiday.jpg"), "not a run").unwrap();
    let out = swarm_out(&["sim", CONFIG, "--duration", "3", "--force"], &other);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("not a run directory"), "{stderr}");
    assert!(other.join("holiday.jpg").is_file());
}

/// A run that goes to its end with λ7 below λmin is not a success: status 5, a FAILED line
/// naming the figure, `failures` in summary.json; `swarm report` of the same directory says
/// the same. The paper's law with a potential too weak to hold the team against the
/// operators (gain 0.01) loses rigidity in the open field within 30 s.
#[test]
fn a_run_that_loses_rigidity_exits_5_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("weak");
    let open_field = CONFIG.replace("paper-six-quadrotors", "open-field");
    let out = swarm_out(&[&["sim", &open_field][..], &WEAK_POTENTIAL].concat(), &run);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(5), "{stderr}");
    assert!(
        stderr.contains("FAILED") && stderr.contains("RIGIDITY LOST"),
        "{stderr}"
    );
    let summary = read_json(run.join("summary.json"));
    assert_eq!(summary["failures"], serde_json::json!(["rigidity_lost"]));
    assert!(summary["lambda7_min"].as_f64().unwrap() < 7.5);

    let out = swarm(&["report", run.to_str().unwrap()]);
    assert_exit(&out, 5, "RIGIDITY LOST");
}

/// A run killed with SIGKILL leaves no summary, but its events and CSVs are on disk as
/// they happened: `swarm report` rebuilds its summary (completed: false, saying it ended
/// without one) with the events recorded before the kill.
#[test]
fn a_sigkilled_run_is_reported_from_what_it_wrote() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["sim", CONFIG, "--duration", "100000", "--out"])
        .arg(&run)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn swarm sim");
    // Operator input starts at t = 2 s and a link appears at t ≈ 2.3 s (the first event
    // rows); then some more seconds of CSV rows. The tables are flushed one after the
    // other once a second, so when rigidity.csv holds 12 s, every table holds 11 s or more
    // (the report cuts them to their common rows).
    let events = run.join("events.csv");
    let rigidity = run.join("rigidity.csv");
    let deadline = Instant::now() + Duration::from_secs(120);
    let lines = |p: &std::path::Path| std::fs::read_to_string(p).map_or(0, |t| t.lines().count());
    while (lines(&events) < 4 || lines(&rigidity) < 600) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(lines(&events) >= 4, "events written as they happen");
    assert!(!run.join("summary.json").exists());

    let out = swarm(&["report", run.to_str().unwrap()]);
    assert_succeeded(&out);
    let summary = read_json(run.join("summary.json"));
    assert_eq!(summary["completed"], false);
    assert!(
        summary["exit_reason"]
            .as_str()
            .unwrap()
            .contains("without a summary"),
        "{summary}"
    );
    assert!(summary["edge_gains"].as_u64().unwrap() >= 1, "{summary}");
    assert!(summary["duration_s"].as_f64().unwrap() >= 10.9, "{summary}");
    assert!(summary["lambda7_min"].as_f64().unwrap() > 7.5, "{summary}");
}

/// `swarm batch` runs every seed, writes one row per run and the aggregate, keeps only
/// the run directories of runs that were not sound, and exits 5 when any was not.
#[test]
fn batch_writes_a_row_per_seed_an_aggregate_and_keeps_unsound_runs() {
    let dir = tempfile::tempdir().unwrap();
    let sound = dir.path().join("sound");
    let out = swarm_out(
        &[
            "batch",
            CONFIG,
            "--seeds",
            "1..3",
            "--jobs",
            "2",
            "--duration",
            "4",
            "--set",
            "sensing.range_noise=0.02",
        ],
        &sound,
    );
    assert_succeeded(&out);
    let table = std::fs::read_to_string(sound.join("batch.csv")).unwrap();
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..3], ["seed", "status", "failures"]);
    let lambda7_col = header.iter().position(|h| *h == "lambda7_min").unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let mut seeds: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    seeds.sort();
    assert_eq!(seeds, ["1", "2", "3"]);
    assert!(
        rows.iter()
            .all(|r| r[1] == "sound" && r.len() == header.len())
    );
    let summary = read_json(sound.join("batch_summary.json"));
    assert_eq!(summary["runs"], 3);
    assert_eq!(summary["sound"], 3);
    let lambda7: Vec<f64> = rows
        .iter()
        .map(|r| r[lambda7_col].parse().unwrap())
        .collect();
    let min = lambda7.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(
        summary["figures"]["lambda7_min"]["min"].as_f64().unwrap(),
        min
    );
    // Sound runs leave no directory behind.
    assert_eq!(std::fs::read_dir(sound.join("runs")).unwrap().count(), 0);

    // A potential too weak to hold the team: every seed loses rigidity.
    let weak = dir.path().join("weak");
    let open_field = CONFIG.replace("paper-six-quadrotors", "open-field");
    let out = swarm_out(
        &[
            &["batch", &open_field, "--seeds", "4,5"][..],
            &WEAK_POTENTIAL,
        ]
        .concat(),
        &weak,
    );
    assert_eq!(
        out.status.code(),
        Some(5),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = read_json(weak.join("batch_summary.json"));
    assert_eq!(summary["unsound"], 2);
    assert_eq!(summary["failures_by_kind"]["rigidity_lost"], 2);
    assert_eq!(summary["unsound_seeds"], serde_json::json!([4, 5]));
    for seed in [4, 5] {
        assert!(
            weak.join(format!("runs/seed-{seed}/summary.json"))
                .is_file()
        );
    }

    // Bad input: status 2, the flag named.
    for (flags, named) in [
        (vec!["--seeds", "9..2"], "--seeds"),
        (vec!["--seeds", "1,1"], "twice"),
        (vec!["--seed", "3"], "--seeds"),
        (vec!["--jobs", "0"], "--jobs"),
    ] {
        let mut args = vec!["batch", CONFIG];
        args.extend(flags.iter());
        let out = swarm(&args);
        assert_eq!(out.status.code(), Some(2), "{flags:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(named),
            "{flags:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn launch_refuses_agent_ids_the_scenario_does_not_have_and_a_world_less_launch_without_run_id() {
    let out = swarm(&["launch", CONFIG, "--agents", "0,9"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--agents 9") && stderr.contains("6 robots"),
        "{stderr}"
    );
    let out = swarm(&["launch", CONFIG, "--no-world", "--agents", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--run-id"),
        "--no-world needs the run to join"
    );
}

#[test]
fn launch_refuses_a_bridge_endpoint_that_is_not_tcp_host_port_and_a_bad_domain() {
    for (flags, named) in [
        (&["--bridge-listen", "nonsense"][..], "not tcp/HOST:PORT"),
        (
            &["--bridge-connect", "udp/1.2.3.4:7447"][..],
            "not tcp/HOST:PORT",
        ),
        (&["--bridge-connect", "tcp/1.2.3.4"][..], "not HOST:PORT"),
        (
            &[
                "--bridge-listen",
                "tcp/0.0.0.0:1",
                "--bridge-connect",
                "tcp/1.2.3.4:1",
            ][..],
            "cannot be used with",
        ),
        (
            &["--domain", "no_underscores"][..],
            "domain \"no_underscores\"",
        ),
    ] {
        let out = swarm(&[&["launch", CONFIG, "--duration", "5"][..], flags].concat());
        assert_eq!(out.status.code(), Some(2), "{flags:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(named), "{flags:?}: {stderr}");
    }
}

/// A duration no run can finish is refused by name, the same through `--duration` and
/// `--set duration=`; positions a layout generated are said to come from it.
#[test]
fn durations_and_layouts_are_refused_naming_what_the_user_wrote() {
    for flags in [
        vec!["sim", CONFIG, "--duration", "1e19"],
        vec!["sim", CONFIG, "--set", "duration=1e19"],
        vec!["check", CONFIG, "--set", "duration=1e300"],
    ] {
        let out = swarm(&flags);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        assert!(
            err.contains("duration = 1e") && err.contains("no run could finish it"),
            "{flags:?}: {err}"
        );
    }
    let lattice = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/lattice-12.toml");
    let out = swarm(&["check", lattice, "--set", "agents.layout.n=64"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("generated by agents.layout"), "{err}");
    // `swarm check` says how long the run will take.
    let out = swarm(&["check", CONFIG]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("wall time      ~"));
}

/// A kill and a restart: while the five survivors are not rigid (λ7 ≈ 0) there is no
/// relative error to speak of. The run's figures stay meaningful (e_λ rel mean 14 738 %
/// before), and `swarm report` reads back every file the run wrote.
#[test]
fn a_kill_and_restart_gives_a_meaningful_relative_error_that_report_reads() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("kill-restart");
    let faults = r#"faults=[{kind="kill",agent=3,at=4.0},{kind="restart",agent=3,at=6.0}]"#;
    let out = swarm_out(&["sim", CONFIG, "--duration", "12", "--set", faults], &run);
    assert!(
        matches!(out.status.code(), Some(0) | Some(5)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = read_json(run.join("summary.json"));
    let rel = summary["e_lambda_rel_mean"].as_f64().unwrap();
    assert!(rel < 0.05, "e_lambda rel mean {rel}");
    let report = swarm(&["report", run.to_str().unwrap()]);
    assert_eq!(
        report.status.code(),
        out.status.code(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
}
