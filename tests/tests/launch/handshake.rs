//! Who may join a run: the handshake refuses a live id, another config or mode, the
//! oracle baseline; agents wait a bounded time and never open the truth topic.

use std::process::{Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use multiprocess_tests::*;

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
