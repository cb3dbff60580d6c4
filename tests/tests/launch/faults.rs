//! Faults of the processes themselves: agents stopped, killed and restarted (scripted or
//! by hand), world-sim killed; how each is detected, reported and ends the run.

use std::process::{Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use multiprocess_tests::*;

/// An agent stopped (SIGSTOP) for a moment and continued is not a death: its interrupted
/// wait is retried, the run completes with all six agents, rigid, and nothing is left in
/// /dev/shm (issue 11: it used to exit silently with status 0).
#[test]
fn an_agent_stopped_and_continued_rejoins_the_lockstep_run() {
    let _guard = serial();
    // A 60 s run (as in `signal_agent_mid_run`) is still going when the agent is
    // continued: lockstep runs ~6x faster than real time on a quiet machine.
    let (mut launch, _, victim, _dir) = signal_agent_mid_run("-STOP", &[], "t-sigstop");
    thread::sleep(Duration::from_millis(200));
    signal(victim, "-CONT");
    thread::sleep(Duration::from_millis(500));
    assert!(
        alive(victim),
        "agent 3 alive after SIGCONT:\n{}",
        launch.output()
    );
    let status = launch.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", launch.output());
    let s = launch.summary();
    assert_eq!(s["completed"], true, "{}", launch.output());
    assert!(s["lambda7_min"].as_f64().unwrap() > s["lambda_min"].as_f64().unwrap());
    assert!(!launch.output().contains("died"), "{}", launch.output());
    assert!(launch.leftovers().is_empty());
}

/// An agent stopped with SIGSTOP in lockstep: world-sim says within 2 s which agent it
/// waits for, and past `--stall-timeout` ends the run with status 3 naming it (files
/// written, nothing left in /dev/shm).
#[test]
fn a_stopped_agent_in_lockstep_is_reported_and_ends_the_run() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stalled");
    let mut launch = Launch::start(
        "t-stalled",
        &out,
        &["--duration", "120", "--stall-timeout", "6"],
    );
    let (_, agents) = launch.pids();
    launch.wait_for_rows(100);
    signal(agents[3], "-STOP");
    let stopped = Instant::now();
    let said = launch
        .wait_line(
            "waits for the commands of agents [3]",
            Duration::from_secs(10),
        )
        .unwrap_or_else(|| panic!("world-sim never said: {}", launch.output()));
    assert!(
        said.duration_since(stopped) < Duration::from_secs(4),
        "said after {:?}",
        said.duration_since(stopped)
    );
    let status = launch.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(3), "{}", launch.output());
    let summary = launch.summary();
    let reason = summary["exit_reason"].as_str().unwrap();
    assert!(reason.contains("agent 3 stalled"), "{reason}");
    // The launcher ended it (SIGKILL reaches a stopped process); if not, end it here.
    if alive(agents[3]) {
        let _ = Command::new("kill")
            .args(["-KILL", &agents[3].to_string()])
            .status();
    }
    assert!(!alive(agents[3]));
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

#[test]
fn a_scripted_kill_and_restart_replay_bit_for_bit_in_lockstep() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scripted");
    // After t ≈ 4.3 s, when the team holds 14 links: a kill before, on the start's
    // minimally rigid 12, leaves five robots that are not rigid.
    let fault = r#"faults=[{kind="kill", agent=3, at=5.0}, {kind="restart", agent=3, at=7.0}]"#;
    let mut launch = Launch::start(
        "t-scripted-kill",
        &out,
        &["--duration", "10", "--set", fault],
    );
    let (_, agents) = launch.pids();
    let status = launch.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "{}", launch.output());
    assert!(!alive(agents[3]));
    assert!(
        launch.output().contains("agent 3 restarted (pid"),
        "{}",
        launch.output()
    );
    assert_eq!(launch.summary()["completed"], true);
    assert_eq!(launch.summary()["failures"], serde_json::json!([]));

    let single = dir.path().join("single");
    let summary = run_in_process(&["duration=10", fault], &single);
    assert!(summary.failures.is_empty(), "{:?}", summary.failures);
    assert_eq!(summary.recoveries.len(), 1, "{:?}", summary.recoveries);
    assert_same_files(
        &out,
        &single,
        &["rigidity.csv", "truth.csv", "agents.csv", "events.csv"],
        "scripted kill and restart",
    );
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.contains("5.000000,agent died,3,"), "{events}");
    assert!(events.contains("7.000000,agent rejoined,3,"), "{events}");
    assert!(
        events.contains(",team count,3,6 alive: 0 1 2 3 4 5"),
        "{events}"
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// A kill that leaves a team that is not rigid (before t ≈ 4.3 s the team holds the
/// start's minimally rigid 12 links: five robots without robot 3 cannot be rigid) is not
/// a completed run that went well: `swarm launch` and `swarm sim` both end with status 5
/// and a FAILED line naming the loss of rigidity, and both summaries say so.
#[test]
fn a_team_its_faults_leave_not_rigid_ends_with_status_5_in_launch_and_in_sim() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("launched");
    let fault = r#"faults=[{kind="kill", agent=3, at=2.0}]"#;
    let mut launch = Launch::start("t-unrigid", &out, &["--duration", "4", "--set", fault]);
    let status = launch.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(5), "{}", launch.output());
    assert!(
        launch.output().contains("FAILED") && launch.output().contains("RIGIDITY LOST"),
        "{}",
        launch.output()
    );
    assert_eq!(
        launch.summary()["failures"],
        serde_json::json!(["rigidity_lost"])
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());

    let single = dir.path().join("single");
    let sim = Command::new(root().join("target/release/swarm"))
        .arg("sim")
        .arg(config())
        .args(["--duration", "4", "--set", fault, "--out"])
        .arg(&single)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&sim.stderr);
    assert_eq!(sim.status.code(), Some(5), "{stderr}");
    assert!(
        stderr.contains("FAILED") && stderr.contains("RIGIDITY LOST"),
        "{stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(single.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["failures"], serde_json::json!(["rigidity_lost"]));
    report_reads(&out);
    report_reads(&single);
}

/// A scripted world-sim kill (SIGKILL at t = 3 s): every agent is gone within a second
/// (it notices the dead node, or the launcher ends it); the launcher removes the run's shared memory,
/// rebuilds the summary from the flushed files (it ends just before the kill) and fails
/// the launch.
#[test]
fn a_killed_world_sim_ends_every_agent_within_a_second_and_the_summary_is_rebuilt() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("world-killed");
    let mut launch = Launch::start(
        "t-world-killed",
        &out,
        &[
            "--duration",
            "6",
            "--set",
            r#"faults=[{kind="kill_world", at=3.0}]"#,
        ],
    );
    let (world, agents) = launch.pids();
    let status = launch.wait(Duration::from_secs(120));
    let output = launch.output();
    assert_eq!(status.code(), Some(1), "{output}");
    assert!(!alive(world));
    assert!(agents.iter().all(|&pid| !alive(pid)));
    assert!(
        output.contains("world-sim was killed by signal 9"),
        "{output}"
    );
    // Each agent leaves by itself (`world-sim is gone`) or on the launcher's SIGTERM,
    // whichever comes first; either way within the second.
    let gone: f64 = output
        .lines()
        .find_map(|l| l.strip_prefix("launch: every process gone "))
        .and_then(|rest| rest.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no exit timing in {output}"));
    assert!(gone < 1.0, "the agents took {gone} s to leave");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(
        summary["exit_reason"]
            .as_str()
            .unwrap()
            .starts_with("ended without a summary"),
        "{summary}"
    );
    let simulated = summary["duration_s"].as_f64().unwrap();
    assert!(simulated > 1.0 && simulated <= 3.0, "{simulated}");
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

#[test]
fn a_killed_agent_is_detected_within_a_second_and_ends_the_run() {
    let _guard = serial();
    let (mut launch, killed, victim, _dir) = kill_agent_mid_run(&[], "t-kill-stop");
    let detected = launch
        .wait_line("agent 3 died", Duration::from_secs(10))
        .expect("death detected");
    assert!(
        detected.saturating_duration_since(killed) < Duration::from_secs(1),
        "detected after {:?}",
        detected - killed
    );
    let status = launch.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(3), "{}", launch.output());
    assert!(
        launch.output().contains(&format!(
            "agent 3 (pid {victim}) was killed by signal 9 (KILL)"
        )),
        "{}",
        launch.output()
    );
    let s = launch.summary();
    assert_eq!(s["completed"], false);
    assert!(s["exit_reason"].as_str().unwrap().contains("agent 3 died"));
    let events = std::fs::read_to_string(launch.out.join("events.csv")).unwrap();
    assert!(events.contains("agent died"), "{events}");
    assert!(
        std::fs::read_to_string(launch.out.join("rigidity.csv"))
            .unwrap()
            .lines()
            .count()
            > 10,
        "logs flushed"
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// `kill -9` of agent 3 with `--on-agent-death continue`: the run goes on, the dead
/// robot hovers; agent 3 started again by hand (the launcher's own command line) finds
/// the run under way, world-sim admits it at its next tick, it boots from its
/// neighbours and the team counts six again. The dips after the death and the rejoin
/// are bounded recoveries: the run ends sound (status 0), the hand-run agent with it.
#[test]
fn with_continue_a_killed_agent_restarted_by_hand_rejoins_the_run() {
    let _guard = serial();
    let run_id = "t-kill-continue";
    let (mut launch, _, _, _dir) = kill_agent_mid_run(
        &["--on-agent-death", "continue", "--duration", "40"],
        run_id,
    );
    launch
        .wait_line("agent 3 died", Duration::from_secs(10))
        .expect("death detected");
    // Dead for a while: its robot hovers meanwhile. Lockstep runs ~8x real time here: a
    // 1 s wait and 20 s simulated once left the hand-run agent no run to join (the death
    // at t = 11.3 s, the end at 20 s after 2.6 s of wall time).
    thread::sleep(Duration::from_millis(300));
    let bin = root().join("target/release");
    let mut again = Command::new(bin.join("agent"))
        .arg("--config")
        .arg(launch.out.join("config.toml"))
        .args(["--id", "3", "--run-id", run_id])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let rejoined = launch.wait_line("agent 3 rejoined", Duration::from_secs(30));
    let status = launch.wait(Duration::from_secs(120));
    let ended = wait_child(&mut again, Duration::from_secs(10));
    if ended.is_none() {
        let _ = again.kill();
        let _ = again.wait();
    }
    assert!(rejoined.is_some(), "{}", launch.output());
    assert!(
        ended.is_some_and(|s| s.success()),
        "the hand-run agent ended with the run: {ended:?}"
    );
    assert_eq!(status.code(), Some(0), "{}", launch.output());
    let events = std::fs::read_to_string(launch.out.join("events.csv")).unwrap();
    let time_of = |what: &str| -> f64 {
        events
            .lines()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no {what} in {events}"))
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (death, rejoin) = (time_of(",agent died,3,"), time_of(",agent rejoined,3,"));
    assert!(rejoin > death);
    assert!(
        events.contains(",team count,3,6 alive: 0 1 2 3 4 5"),
        "{events}"
    );
    // Its reference point holds still while it is dead (the quadrotor hovers at it).
    let dead = reference_x(&launch.out, 3, death + 0.1, rejoin);
    assert!(!dead.is_empty());
    assert!(
        dead.iter().all(|x| *x == dead[0]),
        "the dead agent's reference moved"
    );
    assert!(launch.leftovers().is_empty());
}
