//! Realtime runs: the world ticks on the wall clock, agents step on what arrives.

use std::thread;
use std::time::Duration;

use multiprocess_tests::*;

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
