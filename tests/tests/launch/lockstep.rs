//! Lockstep runs against `swarm sim`: the same numbers bit for bit, whichever flags,
//! team, operator motion, split over launchers or agent program.

use std::process::Command;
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

/// The radio of the comms issue (a state every 10 ms, 10 % lost in bursts of 3, 20 ms
/// delay, 10 ms jitter) applied by every agent process to what it receives: six and twelve
/// robots in lockstep give `swarm sim`'s numbers bit for bit.
#[test]
fn a_lossy_delayed_radio_in_lockstep_equals_swarm_sim_bit_for_bit() {
    let _guard = serial();
    let radio = [
        "comms.rate_hz=100",
        "comms.loss=0.1",
        "comms.burst=3",
        "comms.delay=0.02",
        "comms.jitter=0.01",
    ];
    let flags: Vec<&str> = radio.iter().flat_map(|r| ["--set", *r]).collect();
    let dir = tempfile::tempdir().unwrap();
    for (config, n, seconds) in [
        (root().join("configs/paper-six-quadrotors.toml"), 6, "6"),
        (root().join("configs/lattice-12.toml"), 12, "3"),
    ] {
        let (multi, single) = (
            dir.path().join(format!("multi-{n}")),
            dir.path().join(format!("single-{n}")),
        );
        let mut args = flags.clone();
        args.extend(["--duration", seconds]);
        let mut launch = Launch::start_config(&config, &format!("t-radio-{n}"), &multi, &args);
        assert_eq!(launch.pids().1.len(), n);
        let status = launch.wait(Duration::from_secs(300));
        assert!(status.success(), "{}", launch.output());
        let mut overrides = radio.to_vec();
        let duration = format!("duration={seconds}");
        overrides.push(&duration);
        run_config_in_process(&config, &overrides, &single);
        assert_same_files(
            &multi,
            &single,
            &["rigidity.csv", "truth.csv", "agents.csv"],
            &format!("radio, {n} robots"),
        );
        assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
    }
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

/// `--ros2` publishes what the recorder writes and takes nothing back: a lockstep run
/// publishing to ROS 2 (here to a router that is not there, so that world-sim also goes
/// through its wait for one) equals `swarm sim` without it, bit for bit.
#[test]
fn publishing_to_ros2_leaves_a_lockstep_run_bit_for_bit() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("multi");
    let router = format!("tcp/127.0.0.1:{}", free_port());
    let mut launch = Launch::start(
        "t-ros2",
        &out,
        &[
            "--duration",
            "5",
            "--ros2",
            "--ros2-distro",
            "humble",
            "--ros2-router",
            &router,
        ],
    );
    let status = launch.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", launch.output());
    assert!(
        launch.output().contains("ROS 2 (humble, domain 0)"),
        "{}",
        launch.output()
    );
    let single = dir.path().join("single");
    run_in_process(&["duration=5"], &single);
    assert_same_files(
        &out,
        &single,
        &["rigidity.csv", "truth.csv", "agents.csv"],
        "ros2",
    );
    assert!(launch.leftovers().is_empty(), "{:?}", launch.leftovers());
}
