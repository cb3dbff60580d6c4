//! Nothing left behind: the launcher, world-sim and agents end together (Ctrl-C, a killed
//! launcher, a failing world-sim), runs do not see each other, and no shared memory stays.

use std::process::{Child, Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use multiprocess_tests::*;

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
