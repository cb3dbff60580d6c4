//! The multi-process runtime as a user runs it: `scripts/launch.sh` spawning world-sim and
//! one agent process per robot. Tests run one at a time (they share the machine's two
//! cores), every wait has a timeout, and processes are found by the PIDs the launcher
//! prints, never by name.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use multiprocess_tests::*;

#[test]
fn lockstep_run_holds_rigidity_and_equals_swarm_sim_bit_for_bit() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("multi");
    let mut launch = Launch::start("t-lockstep", &out, &["--duration", "10"]);
    let (ws, agents) = launch.pids();
    // One agent process per robot plus world-sim, while the run goes on.
    assert_eq!(agents.len(), 6);
    // A child may still be the forking shell for a moment after the launcher prints its PID.
    let named = |pid: i32, name: &str| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while exe_name(pid) != name && Instant::now() < deadline {
            thread::sleep(Duration::from_millis(20));
        }
        exe_name(pid) == name
    };
    assert!(named(ws, "world-sim"), "pid {ws}: {}", exe_name(ws));
    for pid in &agents {
        assert!(named(*pid, "agent"), "pid {pid}: {}", exe_name(*pid));
    }
    let status = launch.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", launch.output());
    let s = launch.summary();
    assert_eq!(s["completed"], true);
    assert!(s["lambda7_min"].as_f64().unwrap() > s["lambda_min"].as_f64().unwrap());
    assert_eq!(s["collisions"], 0);
    assert!(s["e_lambda_rel_mean"].as_f64().unwrap() <= 0.05);
    assert!(s["e_lambda_rel_p95"].as_f64().unwrap() <= 0.20);
    assert!(s["position_error_mean"].as_f64().unwrap() <= 0.05);
    assert!(s["tracking_error_mean"].as_f64().unwrap() <= 0.05);

    // The same scenario in one process: identical time series.
    let single = dir.path().join("single");
    run_in_process(&["duration=10"], &single);
    assert_same_files(&out, &single, &["rigidity.csv", "truth.csv"], "lockstep");
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

#[test]
fn realtime_run_completes_with_a_complete_run_directory() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rt");
    let mut launch = Launch::start(
        "t-realtime",
        &out,
        &["--mode", "realtime", "--duration", "3"],
    );
    let status = launch.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", launch.output());
    for file in [
        "config.toml",
        "rigidity.csv",
        "truth.csv",
        "events.csv",
        "summary.json",
        "report.html",
    ] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let s = launch.summary();
    assert_eq!(s["completed"], true);
    assert!((s["duration_s"].as_f64().unwrap() - 3.0).abs() < 1e-6);
    for key in ["messages_dropped", "messages_late", "loop_jitter_p99_us"] {
        assert!(s.get(key).is_some(), "{key}");
    }
    // Realtime: wall time close to simulated time.
    assert!(s["wall_s"].as_f64().unwrap() >= 2.9);
    assert!(launch.leftovers().is_empty());
}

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

/// Realtime: an agent stopped for a second no longer leaves its robot flying on its last
/// command. World-sim holds the robot at hover after 50 ms without a command (an event
/// says so), its reference stays put, and when the agent is continued it skips the steps
/// it missed, its commands come back (another event), and the run completes without a
/// collision or a death.
#[test]
fn realtime_a_stalled_agents_robot_is_held_at_hover_until_it_resumes() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stalled");
    let mut launch = Launch::start(
        "t-rt-stall",
        &out,
        &["--mode", "realtime", "--duration", "10"],
    );
    let (_, agents) = launch.pids();
    launch
        .wait_line("launch: run", Duration::from_secs(30))
        .unwrap();
    // Past t ≈ 4.3 s, when the team holds 14 links: before, on the start's minimally
    // rigid 12 or 13, the five others without robot 3's broadcasts are not rigid.
    thread::sleep(Duration::from_millis(5500));
    let victim = agents[3];
    signal(victim, "-STOP");
    thread::sleep(Duration::from_millis(1000));
    signal(victim, "-CONT");
    let status = launch.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", launch.output());
    let s = launch.summary();
    assert_eq!(s["completed"], true);
    assert_eq!(s["collisions"], 0);
    assert!(!launch.output().contains("died"), "{}", launch.output());
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    let time_of = |event: &str| -> Option<f64> {
        events
            .lines()
            .filter(|l| l.contains(event) && l.split(',').nth(2) == Some("3"))
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .find(|t: &f64| *t > 1.0)
    };
    let held = time_of("commands stalled").unwrap_or_else(|| panic!("no stall event:\n{events}"));
    let resumed = time_of("commands resumed")
        .filter(|t| *t > held)
        .unwrap_or_else(|| panic!("no resume event after the stall:\n{events}"));
    assert!(resumed - held > 0.5, "held {held} s, resumed {resumed} s");
    // While held, robot 3's reference point does not move.
    let during = reference_x(&out, 3, held + 0.05, resumed - 0.05);
    assert!(during.len() > 5, "{} rows while held", during.len());
    assert!(
        during.iter().all(|x| *x == during[0]),
        "the held robot's reference moved"
    );
    assert!(launch.leftovers().is_empty());
}

/// A scripted kill and restart (`[[faults]]`, here through `--set`) replay in the
/// multi-process lockstep run exactly as in `swarm sim`: agent 3's process kills itself
/// (SIGKILL) at t = 3 s, world-sim records the death at the same tick and goes on with the
/// others; the launcher starts a new agent 3 at once, which finds the run under way and
/// says "ready"; world-sim admits it at t = 5 s, it boots from its neighbours and the team
/// counts six again. Time series, estimates and events equal the in-process run's, and
/// the dip after the death is a bounded recovery (status 0).
/// Twelve agent processes (`configs/lattice-12.toml`: a layout, derived gains) in
/// lockstep give the in-process run's numbers bit for bit (measured: 10 s simulated in
/// 9.1 s of wall time on 2 cores).
#[test]
fn twelve_agents_in_lockstep_equal_swarm_sim_bit_for_bit() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let (multi, single) = (dir.path().join("multi"), dir.path().join("single"));
    let config = root().join("configs/lattice-12.toml");
    let mut launch = Launch::start_config(&config, "t-lockstep-12", &multi, &["--duration", "4"]);
    assert_eq!(launch.pids().1.len(), 12);
    let status = launch.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", launch.output());
    assert_eq!(launch.summary()["completed"], true);
    run_config_in_process(&config, &["duration=4"], &single);
    assert_same_files(
        &multi,
        &single,
        &["rigidity.csv", "truth.csv"],
        "lockstep-12",
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// A generated 12-robot scenario whose operator drives its robot through a teammate
/// (`swarm generate`'s push_teammate): the safety filter acts in every agent process as
/// in `swarm sim`, and the lockstep run gives the in-process run's numbers bit for bit.
#[test]
fn a_generated_push_in_lockstep_equals_swarm_sim_bit_for_bit() {
    use scenario::generate::{Family, Motion, Room, Spec, generate};
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let spec = Spec {
        family: Family::Lattice,
        room: Room::Pillar,
        motion: Motion::PushTeammate,
        n: 12,
        seed: 2,
        duration: 10.0,
        operator_speed: scenario::generate::OPERATOR_SPEED,
    };
    let generated = generate(&spec).unwrap();
    let config = dir.path().join(format!("{}.toml", generated.name));
    std::fs::write(&config, &generated.toml).unwrap();
    let (multi, single) = (dir.path().join("multi"), dir.path().join("single"));
    let mut launch = Launch::start_config(&config, "t-push-12", &multi, &[]);
    assert_eq!(launch.pids().1.len(), 12);
    let status = launch.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", launch.output());
    assert_eq!(launch.summary()["completed"], true);
    run_config_in_process(&config, &[], &single);
    assert_same_files(
        &multi,
        &single,
        &["rigidity.csv", "truth.csv", "agents.csv"],
        "generated push, 12 robots",
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// Team steering in twelve agent processes: the operators' mean input reaches every
/// robot through the consensus channels of the broadcasts, as in `swarm sim`, bit for bit.
#[test]
fn team_steering_in_lockstep_equals_swarm_sim_bit_for_bit() {
    use scenario::generate::{Family, Motion, Room, Spec, generate};
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let spec = Spec {
        family: Family::Blob,
        room: Room::Forest,
        motion: Motion::East,
        n: 12,
        seed: 1,
        duration: 8.0,
        operator_speed: scenario::generate::OPERATOR_SPEED,
    };
    let generated = generate(&spec).unwrap();
    let config = dir.path().join(format!("{}.toml", generated.name));
    std::fs::write(&config, &generated.toml).unwrap();
    let (multi, single) = (dir.path().join("multi"), dir.path().join("single"));
    let team = "controller.steering=team";
    let mut launch = Launch::start_config(&config, "t-team-12", &multi, &["--set", team]);
    let status = launch.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", launch.output());
    let summary = run_config_in_process(&config, &[team], &single);
    assert!(
        summary.follow_ratio > 0.8,
        "the team follows: {}",
        summary.follow_ratio
    );
    assert_same_files(
        &multi,
        &single,
        &["rigidity.csv", "truth.csv", "agents.csv"],
        "team steering, 12 robots",
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// `kill -9` of the launcher: nothing is left flying unsupervised. World-sim and every
/// agent get SIGTERM from the kernel as their parent dies and end within 2 s, world-sim
/// writing the run's files as on Ctrl-C (its summary says it was stopped).
#[test]
fn children_end_when_their_launcher_is_killed() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("orphans");
    let mut launch = Launch::start("t-orphans", &out, &["--duration", "120"]);
    let (world, agents) = launch.pids();
    // Flying: the first rows are written.
    launch.wait_for_rows(100);
    launch.child.kill().unwrap();
    let killed = Instant::now();
    let _ = launch.child.wait();
    let everyone: Vec<i32> = std::iter::once(world).chain(agents).collect();
    while everyone.iter().any(|&p| alive(p)) && killed.elapsed() < Duration::from_secs(10) {
        thread::sleep(Duration::from_millis(20));
    }
    let gone_after = killed.elapsed();
    assert!(
        everyone.iter().all(|&p| !alive(p)),
        "still alive 10 s after the launcher: {:?}",
        everyone.iter().filter(|&&p| alive(p)).collect::<Vec<_>>()
    );
    assert!(
        gone_after < Duration::from_secs(2),
        "gone after {gone_after:?}"
    );
    let summary = launch.summary();
    assert_eq!(summary["completed"], false, "{summary}");
    report_reads(&out);
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// `swarm report` reads a run directory back (every file a run writes, its own tools can
/// read).
fn report_reads(dir: &Path) {
    let out = Command::new(root().join("target/release/swarm"))
        .arg("report")
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        matches!(out.status.code(), Some(0) | Some(5)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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

/// The same script in realtime: world-sim goes on ticking (and serving the dead agent's
/// id) until it notices the death, while the launcher has started the new process; that
/// process leaves those measurements to the dead one, says "ready" and is admitted at the
/// scripted time, so it rejoins and gets the run's end like every other agent.
#[test]
fn a_scripted_restart_in_realtime_rejoins_and_ends_with_the_run() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scripted-rt");
    let fault = r#"faults=[{kind="kill", agent=3, at=5.0}, {kind="restart", agent=3, at=7.0}]"#;
    let mut launch = Launch::start(
        "t-scripted-rt",
        &out,
        &["--mode", "realtime", "--duration", "9", "--set", fault],
    );
    let status = launch.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "{}", launch.output());
    let output = launch.output();
    assert!(output.contains("agent 3 restarted (pid"), "{output}");
    assert!(!output.contains("world-sim is gone"), "{output}");
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.contains(",agent died,3,"), "{events}");
    assert!(events.contains("7.000000,agent rejoined,3,"), "{events}");
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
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

/// A run id in use is refused, naming the process that holds it: a second launch (before
/// it starts anything), a second world-sim, a second agent with a running agent's id. The
/// live run is not disturbed (it used to fail with `ExceedsMaxSupportedPublishers`).
#[test]
fn a_live_run_id_or_agent_id_is_refused_by_name() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("first");
    let mut launch = Launch::start("t-in-use", &out, &["--duration", "30"]);
    launch
        .wait_line("launch: run", Duration::from_secs(30))
        .unwrap();
    let (ws, agents) = launch.pids();
    let resolved = out.join("config.toml");
    let bin = root().join("target/release");
    let refused = |cmd: &mut Command, who: &str| {
        let o = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{who}: {stderr}");
        assert!(stderr.contains("is in use"), "{who}: {stderr}");
        stderr.to_string()
    };
    let second = refused(
        Command::new(bin.join("swarm"))
            .arg("launch")
            .arg(config())
            .args([
                "--run-id",
                "t-in-use",
                "--out",
                dir.path().join("second").to_str().unwrap(),
            ]),
        "launch",
    );
    assert!(
        !dir.path().join("second").exists(),
        "nothing started: {second}"
    );
    let world = refused(
        Command::new(bin.join("world-sim"))
            .arg("--config")
            .arg(&resolved)
            .args(["--run-id", "t-in-use", "--out"])
            .arg(dir.path().join("third")),
        "world-sim",
    );
    assert!(
        world.contains(&format!("world-sim is running (pid {ws})")),
        "{world}"
    );
    let agent = refused(
        Command::new(bin.join("agent"))
            .arg("--config")
            .arg(&resolved)
            .args(["--id", "2", "--run-id", "t-in-use"]),
        "agent",
    );
    assert!(
        agent.contains(&format!("agent-2 is running (pid {})", agents[2])),
        "{agent}"
    );
    let status = launch.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", launch.output());
    assert_eq!(launch.summary()["completed"], true);
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

/// World-sim and six agents started by hand (no launcher to clean up after them) leave
/// nothing in /dev/shm: each removes its node, and the last one out the run's management
/// segment (it used to stay until the next launch).
#[test]
fn a_hand_run_world_sim_and_agents_leave_nothing_behind() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let (scenario, _) = sim::load_checked(&config(), &["duration=3".to_owned()]).unwrap();
    let resolved = dir.path().join("config.toml");
    std::fs::write(&resolved, scenario.to_toml()).unwrap();
    let bin = root().join("target/release");
    let run_id = "t-by-hand";
    let mut world = Command::new(bin.join("world-sim"))
        .arg("--config")
        .arg(&resolved)
        .args(["--run-id", run_id, "--out"])
        .arg(dir.path().join("run"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut agents: Vec<Child> = (0..scenario.n())
        .map(|i| {
            Command::new(bin.join("agent"))
                .arg("--config")
                .arg(&resolved)
                .args(["--id", &i.to_string(), "--run-id", run_id])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let deadline = Instant::now() + Duration::from_secs(120);
    let reap = |child: &mut Child, who: &str| loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{who} did not end");
        }
        thread::sleep(Duration::from_millis(20));
    };
    assert!(reap(&mut world, "world-sim").success());
    for (i, a) in agents.iter_mut().enumerate() {
        assert!(reap(a, &format!("agent {i}")).success());
    }
    let run = wire::Run::new(run_id, 0).unwrap();
    let left = wire::leftover_files(run.config(), &run.prefix());
    assert!(left.is_empty(), "{left:?}");
}

/// Sends `sig` to agent 3 a little into a run (60 s unless `flags` set `--duration`).
fn signal_agent_mid_run(
    sig: &str,
    flags: &[&str],
    run_id: &str,
) -> (Launch, Instant, i32, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("signalled");
    // A 60 s run unless the flags say otherwise.
    let mut args = if flags.contains(&"--duration") {
        Vec::new()
    } else {
        vec!["--duration", "60"]
    };
    args.extend_from_slice(flags);
    let launch = Launch::start(run_id, &out, &args);
    let (_, agents) = launch.pids();
    launch
        .wait_line("launch: run", Duration::from_secs(30))
        .unwrap();
    thread::sleep(Duration::from_millis(1500));
    let victim = agents[3];
    signal(victim, sig);
    (launch, Instant::now(), victim, dir)
}

/// Kills agent 3 with SIGKILL a little into the run.
fn kill_agent_mid_run(flags: &[&str], run_id: &str) -> (Launch, Instant, i32, tempfile::TempDir) {
    signal_agent_mid_run("-KILL", flags, run_id)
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

#[test]
fn two_concurrent_runs_do_not_see_each_other() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let mut first = Launch::start("t-concurrent-a", &a, &["--duration", "5"]);
    let mut second = Launch::start("t-concurrent-b", &b, &["--duration", "5"]);
    let (sa, sb) = (
        first.wait(Duration::from_secs(300)),
        second.wait(Duration::from_secs(300)),
    );
    assert!(sa.success(), "{}", first.output());
    assert!(sb.success(), "{}", second.output());
    assert_eq!(first.summary()["completed"], true);
    // Same config and seed, no crosstalk: the same numbers.
    assert_eq!(
        std::fs::read(a.join("rigidity.csv")).unwrap(),
        std::fs::read(b.join("rigidity.csv")).unwrap()
    );
    assert!(first.leftovers().is_empty() && second.leftovers().is_empty());
}

#[test]
fn ctrl_c_stops_every_child_and_flushes_the_logs() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("int");
    let mut launch = Launch::start("t-ctrl-c", &out, &["--duration", "120"]);
    let (ws, agents) = launch.pids();
    thread::sleep(Duration::from_millis(1500));
    signal(launch.child.id() as i32, "-INT");
    let status = launch.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(4), "{}", launch.output());
    for pid in std::iter::once(ws).chain(agents) {
        assert!(!alive(pid), "pid {pid} still running");
    }
    let s = launch.summary();
    assert_eq!(s["completed"], false);
    assert_eq!(s["exit_reason"], "stopped");
    assert!(
        std::fs::read_to_string(out.join("rigidity.csv"))
            .unwrap()
            .lines()
            .count()
            > 10
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}

#[test]
fn agents_never_open_the_truth_topic() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let mut launch = Launch::start("t-truth", &dir.path().join("truth"), &["--duration", "20"]);
    launch.pids();
    thread::sleep(Duration::from_millis(1500));
    let run = wire::Run::new("t-truth", 6).unwrap();
    let inspector = run
        .node(&wire::NodeRole::Tool("inspector".to_owned()))
        .unwrap();
    let truth = run.truth(&inspector).unwrap();
    let mut on_truth = Vec::new();
    use iceoryx2::prelude::*;
    truth
        .nodes(|state| {
            if let NodeState::Alive(view) = state {
                use iceoryx2::node::NodeView;
                on_truth.push(
                    view.details()
                        .as_ref()
                        .map(|d| d.name().to_string())
                        .unwrap_or_default(),
                );
            }
            CallbackProgression::Continue
        })
        .unwrap();
    let all: Vec<String> = wire::list_nodes(run.config())
        .unwrap()
        .into_iter()
        .filter(|n| n.alive)
        .map(|n| n.name)
        .collect();
    drop(truth);
    drop(inspector);
    signal(launch.child.id() as i32, "-TERM");
    launch.wait(Duration::from_secs(30));
    assert!(on_truth.iter().any(|n| n == "world-sim"), "{on_truth:?}");
    assert!(
        on_truth.iter().all(|n| !n.starts_with("agent")),
        "an agent opened the truth topic: {on_truth:?}"
    );
    for i in 0..6 {
        assert!(
            all.contains(&format!("agent-{i}")),
            "agent-{i} node missing from {all:?}"
        );
    }
}

#[test]
fn a_launch_after_a_kill_9_of_the_previous_one_starts_cleanly() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let crashed = Launch::start(
        "t-crashed",
        &dir.path().join("crashed"),
        &["--duration", "60"],
    );
    let (ws, agents) = crashed.pids();
    // The run is flying, so every service it uses exists.
    crashed.wait_for_rows(100);
    // Everything dies at once, with no chance to clean up. The launcher is stopped first:
    // killed first, its children would get their parent-death SIGTERM and clean up before
    // the SIGKILL below reaches them.
    let launcher = crashed.child.id() as i32;
    signal(launcher, "-STOP");
    for pid in std::iter::once(ws).chain(agents.iter().copied()) {
        signal(pid, "-KILL");
    }
    signal(launcher, "-KILL");
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::iter::once(ws).chain(agents.iter().copied()).any(alive) && Instant::now() < deadline
    {
        thread::sleep(Duration::from_millis(20));
    }
    assert!(
        !crashed.leftovers().is_empty(),
        "a kill -9 leaves resources behind"
    );
    let mut next = Launch::start(
        "t-after-crash",
        &dir.path().join("next"),
        &["--duration", "3"],
    );
    let status = next.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", next.output());
    assert!(
        crashed.leftovers().is_empty(),
        "stale resources of the crashed run: {:?}",
        crashed.leftovers()
    );
    assert!(next.leftovers().is_empty());
}

/// `swarm launch` resolves the scenario once and every process loads it: each run flag
/// reaches the agents too, so the run equals `swarm sim` with the same flags, bit for
/// bit, in every time series.
#[test]
fn every_launch_flag_reaches_every_process_bit_for_bit() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    // --seed changes the agents' initial guesses, --duration the row count, --set the
    // position estimator of every agent from the first tick.
    let cases: [(&str, &[&str]); 3] = [
        ("seed", &["--seed", "7", "--duration", "3"]),
        ("duration", &["--duration", "3.5"]),
        (
            "set",
            &["--set", "estimator.position_gain=1.0", "--duration", "3"],
        ),
    ];
    for (name, flags) in cases {
        let out = dir.path().join(format!("multi-{name}"));
        let mut launch = Launch::start(&format!("t-flag-{name}"), &out, flags);
        let status = launch.wait(Duration::from_secs(120));
        assert!(status.success(), "{name}: {}", launch.output());
        let single = dir.path().join(format!("single-{name}"));
        let swarm = root().join("target/release/swarm");
        let sim = Command::new(&swarm)
            .arg("sim")
            .arg(config())
            .args(flags)
            .arg("--out")
            .arg(&single)
            .output()
            .unwrap();
        assert!(
            sim.status.success(),
            "{}",
            String::from_utf8_lossy(&sim.stderr)
        );
        let files = ["rigidity.csv", "truth.csv", "agents.csv", "weights.csv"];
        assert_same_files(&out, &single, &files, name);
        assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
    }
    // The flags did change the runs (a flag that reached nobody would leave the default).
    let rows = |name: &str| {
        std::fs::read_to_string(dir.path().join(format!("multi-{name}/rigidity.csv")))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(rows("duration"), 1 + 175, "3.5 s at 50 Hz");
    assert_ne!(
        std::fs::read(dir.path().join("multi-seed/agents.csv")).unwrap()[..2000],
        std::fs::read(dir.path().join("multi-set/agents.csv")).unwrap()[..2000]
    );
}

/// Two launchers split one run under one run id: world-sim and agents 0–2 from one, agents
/// 3–5 from the other (`--no-world`), as two hosts would behind a bridge. World-sim waits
/// for all six; the numbers are `swarm sim`'s bit for bit; an agent id the run already
/// has is refused by name; both launchers end well and leave nothing behind.
#[test]
fn two_launchers_split_one_run_and_equal_swarm_sim_bit_for_bit() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("multi");
    let flags = ["--duration", "4"];
    let mut first = Launch::start(
        "t-split",
        &out,
        &[&flags[..], &["--agents", "0,1,2"]].concat(),
    );
    let (_, agents) = first.pids();
    assert_eq!(agents.len(), 3, "{}", first.output());
    let mut second = Launch::start_agents_only(
        "t-split",
        &out,
        &[&flags[..], &["--agents", "3,4,5"]].concat(),
    );
    second
        .wait_line(
            "no world-sim here; 3 agents (ids 3,4,5",
            Duration::from_secs(60),
        )
        .unwrap_or_else(|| panic!("{}", second.output()));
    // An agent id the run has is refused before anything starts.
    let taken = Command::new(root().join("target/release/swarm"))
        .arg("launch")
        .arg(config())
        .args([
            "--run-id",
            "t-split",
            "--no-world",
            "--agents",
            "1",
            "--duration",
            "4",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&taken.stderr);
    assert_eq!(taken.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("agent-1 is running"), "{stderr}");

    let status = first.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", first.output());
    let status = second.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", second.output());
    assert!(
        second
            .output()
            .contains("the agents of this launch ended (status 0)"),
        "{}",
        second.output()
    );
    assert_eq!(first.summary()["completed"], true);
    let single = dir.path().join("single");
    run_in_process(&["duration=4"], &single);
    let files = ["rigidity.csv", "truth.csv", "agents.csv", "weights.csv"];
    assert_same_files(&out, &single, &files, "split");
    assert!(first.leftovers().is_empty(), "{:?}", first.leftovers());
}

/// An agent started without a world-sim (a host whose other half never came up) does not
/// wait for ever: after `--startup-timeout` it exits 1 saying what it waited for, and
/// leaves nothing in /dev/shm; a bad timeout is refused.
#[test]
fn an_agent_without_a_world_sim_gives_up_after_its_startup_timeout() {
    let _guard = serial();
    let bin = root().join("target/release");
    let run_id = "t-no-world";
    let started = Instant::now();
    let mut agent = Children(vec![
        Command::new(bin.join("agent"))
            .arg("--config")
            .arg(config())
            .args(["--id", "2", "--run-id", run_id, "--startup-timeout", "1"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ]);
    let status = wait_child(&mut agent.0[0], Duration::from_secs(30)).expect("agent ends");
    let mut err = String::new();
    std::io::Read::read_to_string(&mut agent.0[0].stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("world-sim did not start the run within 1s"),
        "{err}"
    );
    assert!(started.elapsed() >= Duration::from_secs(1));
    let run = wire::Run::new(run_id, 0).unwrap();
    let left = wire::leftover_files(run.config(), &run.prefix());
    assert!(left.is_empty(), "{left:?}");
    let out = Command::new(bin.join("agent"))
        .arg("--config")
        .arg(config())
        .args(["--id", "2", "--run-id", run_id, "--startup-timeout=-3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--startup-timeout -3"));
}

/// World-sim and agents started by hand: an agent whose resolved config or mode differs
/// from world-sim's is refused at the handshake, and both say why.
#[test]
fn an_agent_with_another_config_or_mode_is_refused_at_the_handshake() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let other = dir.path().join("other.toml");
    let text = std::fs::read_to_string(config()).unwrap();
    std::fs::write(&other, text.replace("seed = 1", "seed = 9")).unwrap();
    assert_ne!(std::fs::read_to_string(&other).unwrap(), text);
    let bin = root().join("target/release");
    for (case, odd_config, odd_mode) in [
        ("config", other.clone(), "lockstep"),
        ("mode", config(), "realtime"),
    ] {
        let run_id = format!("t-refuse-{case}");
        let mut world = Children(Vec::new());
        world.0 = vec![
            Command::new(bin.join("world-sim"))
                .arg("--config")
                .arg(config())
                // The file as it is: the agents load it too (agent 3 a changed copy).
                .args(["--run-id", &run_id, "--startup-timeout", "30"])
                .arg("--out")
                .arg(dir.path().join(case))
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        ];
        let mut agents = Children(Vec::new());
        agents.0 = (0..6)
            .map(|i| {
                let (cfg, mode) = if i == 3 {
                    (odd_config.clone(), odd_mode)
                } else {
                    (config(), "lockstep")
                };
                Command::new(bin.join("agent"))
                    .arg("--config")
                    .arg(cfg)
                    .args(["--id", &i.to_string(), "--run-id", &run_id, "--mode", mode])
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let status = wait_child(&mut world.0[0], Duration::from_secs(60))
            .unwrap_or_else(|| panic!("{case}: world-sim did not end"));
        let mut world_err = String::new();
        std::io::Read::read_to_string(&mut world.0[0].stderr.take().unwrap(), &mut world_err)
            .unwrap();
        assert_eq!(status.code(), Some(2), "{case}: {world_err}");
        assert!(
            world_err.contains("agent 3")
                && world_err.contains(if case == "config" {
                    "different config"
                } else {
                    "another mode"
                }),
            "{case}: {world_err}"
        );
        let odd_status =
            wait_child(&mut agents.0[3], Duration::from_secs(30)).expect("agent 3 ends");
        let mut odd_err = String::new();
        std::io::Read::read_to_string(&mut agents.0[3].stderr.take().unwrap(), &mut odd_err)
            .unwrap();
        assert_eq!(odd_status.code(), Some(2), "{case}: {odd_err}");
        assert!(
            odd_err.contains("refused by world-sim"),
            "{case}: {odd_err}"
        );
        for (i, agent) in agents.0.iter_mut().enumerate() {
            let ended = wait_child(agent, Duration::from_secs(30));
            if ended.is_none() {
                let _ = agent.kill();
                let _ = agent.wait();
                panic!("{case}: agent {i} did not end after the refusal");
            }
        }
        let _ = wire::cleanup(Some(&run_id));
        let run = wire::Run::new(&run_id, 0).unwrap();
        assert!(
            wire::leftover_files(run.config(), &run.prefix()).is_empty(),
            "{case}: resources left"
        );
    }
}

/// A world-sim that fails at once (fixture): the launch says so, exits with its status,
/// and ends the agents it started instead of waiting for them.
#[test]
fn a_world_sim_that_fails_at_once_fails_the_launch() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let fixtures = root().join("tests/fixtures/failing-world-sim");
    let mut launch = Launch::start(
        "t-world-fails",
        &dir.path().join("fails"),
        &["--bin-dir", fixtures.to_str().unwrap(), "--duration", "3"],
    );
    let (_, agents) = launch.pids();
    let started = Instant::now();
    let status = launch.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(1), "{}", launch.output());
    assert!(
        launch
            .output()
            .contains("launch: world-sim exited with status 1"),
        "{}",
        launch.output()
    );
    assert!(
        started.elapsed() < Duration::from_secs(4),
        "{:?}",
        started.elapsed()
    );
    for pid in agents {
        assert!(!alive(pid), "agent pid {pid} still running");
    }
}

/// examples/custom-agent (its own `step`, the same ports and handshake) runs a whole
/// launch with world-sim unchanged.
#[test]
fn a_custom_agent_runs_on_the_same_ports() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("custom");
    let custom = root().join("target/release/custom-agent");
    let mut launch = Launch::start(
        "t-custom",
        &out,
        &["--agent-bin", custom.to_str().unwrap(), "--duration", "3"],
    );
    let (_, agents) = launch.pids();
    let named = |pid: i32| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while exe_name(pid) != "custom-agent" && Instant::now() < deadline {
            thread::sleep(Duration::from_millis(20));
        }
        exe_name(pid) == "custom-agent"
    };
    assert!(named(agents[0]), "{}", exe_name(agents[0]));
    let status = launch.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", launch.output());
    let s = launch.summary();
    assert_eq!(s["completed"], true);
    assert_eq!(s["collisions"], 0);
    // The spring law estimates no eigenvalue: every agent broadcasts λ̂7 = λ̂8 = 0, and no
    // certificate (empty).
    let rigidity = std::fs::read_to_string(out.join("rigidity.csv")).unwrap();
    let header: Vec<&str> = rigidity.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = rigidity.lines().last().unwrap().split(',').collect();
    for (name, value) in header.iter().zip(&last) {
        if name.starts_with("lambda7_hat_") || name.starts_with("lambda8_hat_") {
            assert_eq!(*value, "0", "{name}");
        } else if name.starts_with("lambda7_bound_") {
            assert_eq!(*value, "", "{name}");
        }
    }
    assert!(launch.leftovers().is_empty());
}

/// The oracle baseline feeds the controller the truth, so it never reaches an agent
/// process: `swarm launch` and `agent` refuse it, naming the key.
#[test]
fn the_oracle_baseline_is_refused_by_every_multi_process_entry() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let mut launch = Launch::start(
        "t-oracle",
        &dir.path().join("oracle"),
        &["--set", "estimator.mode=oracle", "--duration", "3"],
    );
    let status = launch.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(2), "{}", launch.output());
    assert!(
        launch.output().contains("estimator.mode = \"oracle\""),
        "{}",
        launch.output()
    );
    // An agent given a resolved oracle config by hand.
    let oracle = dir.path().join("oracle.toml");
    let (mut scenario, _) = sim::load_checked(&config(), &[]).unwrap();
    scenario.estimator.mode = scenario::EstimatorMode::Oracle;
    std::fs::write(&oracle, scenario.to_toml()).unwrap();
    let out = Command::new(root().join("target/release/agent"))
        .arg("--config")
        .arg(&oracle)
        .args(["--id", "0", "--run-id", "t-oracle-agent"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("agent refuses it"), "{stderr}");
}

/// Half a team and no other launcher (or a bridge whose other side never comes): world-sim
/// gives up after --startup-timeout and names the agents that never appeared.
#[test]
fn a_run_missing_agents_names_them_when_its_startup_times_out() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("half");
    let mut launch = Launch::start(
        "t-half",
        &out,
        &[
            "--duration",
            "5",
            "--agents",
            "0,1,2",
            "--startup-timeout",
            "2",
        ],
    );
    let status = launch.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "{}", launch.output());
    assert!(
        launch
            .output()
            .contains("[3, 4, 5] never appeared (no boot state)"),
        "{}",
        launch.output()
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}
