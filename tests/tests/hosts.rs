//! Runs across hosts, emulated by iceoryx2 domains on one machine joined by `swarm-bridge`
//! over the loopback interface: equal to `swarm sim` bit for bit, the death of a bridge,
//! and who may join a run (admission, mutual TLS).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use multiprocess_tests::*;

/// Two hosts on one machine: iceoryx2 domain `a` holds world-sim, agents 0–2 and the
/// listening bridge; domain `b` agents 3–5 and the bridge that connects to it, over TCP
/// on the loopback interface. Neither domain sees the other's shared memory.
fn start_two_hosts(run_id: &str, out: &Path, flags: &[&str]) -> (Launch, Launch) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    start_two_hosts_at(run_id, out, flags, &endpoint, &[], &[])
}

/// [`start_two_hosts`] at `endpoint`, with flags for host a's and host b's launch.
fn start_two_hosts_at(
    run_id: &str,
    out: &Path,
    flags: &[&str],
    endpoint: &str,
    a_flags: &[&str],
    b_flags: &[&str],
) -> (Launch, Launch) {
    let a = Launch::start(
        run_id,
        out,
        &[
            flags,
            a_flags,
            &[
                "--agents",
                "0,1,2",
                "--domain",
                "a",
                "--bridge-listen",
                endpoint,
            ],
        ]
        .concat(),
    );
    let b = Launch::start_agents_only(
        run_id,
        out,
        &[
            flags,
            b_flags,
            &[
                "--agents",
                "3,4,5",
                "--domain",
                "b",
                "--bridge-connect",
                endpoint,
            ],
        ]
        .concat(),
    );
    (a, b)
}

/// The files a run left in any domain of a run across hosts.
fn leftovers_in_domains(run_id: &str) -> Vec<PathBuf> {
    ["a", "b", "c", "d"]
        .iter()
        .flat_map(|d| {
            let run = wire::Run::in_domain(run_id, Some(d), 0).unwrap();
            wire::leftover_files(run.config(), &run.prefix())
        })
        .collect()
}

/// The PID of the live node `name` in domain `domain` of `run_id`, waiting up to 60 s.
fn node_pid(run_id: &str, domain: &str, name: &str) -> i32 {
    let run = wire::Run::in_domain(run_id, Some(domain), 0).unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let found = wire::list_nodes(run.config())
            .unwrap()
            .into_iter()
            .find(|n| n.alive && n.name == name)
            .and_then(|n| n.pid);
        if let Some(pid) = found {
            return pid;
        }
        assert!(
            Instant::now() < deadline,
            "no node {name} in domain {domain}"
        );
        thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn two_hosts_bridged_over_zenoh_equal_swarm_sim_bit_for_bit() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("multi");
    let (mut a, mut b) = start_two_hosts("t-hosts", &out, &["--duration", "4"]);
    let (world_pid, agents_a) = a.pids();
    let (bridge_a, bridge_b) = (a.bridge_pid(), b.bridge_pid());
    assert_eq!(agents_a.len(), 3, "{}", a.output());
    // Each domain holds its own processes and, for the other host's, its bridge's proxies:
    // the shared memory of one is not the other's.
    assert_eq!(node_pid("t-hosts", "b", "world-sim"), bridge_b);
    assert_eq!(node_pid("t-hosts", "a", "agent-4"), bridge_a);
    assert_eq!(node_pid("t-hosts", "a", "world-sim"), world_pid);
    assert_ne!(node_pid("t-hosts", "a", "agent-1"), bridge_a);

    let status = a.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", a.output());
    let status = b.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", b.output());
    let s = a.summary();
    assert_eq!(s["completed"], true);
    let single = dir.path().join("single");
    run_in_process(&["duration=4"], &single);
    let files = [
        "rigidity.csv",
        "truth.csv",
        "agents.csv",
        "weights.csv",
        "events.csv",
    ];
    assert_same_files(&out, &single, &files, "two hosts");
    // Both directions of the link measured: every message came, with a one-way latency.
    let links = s["bridge_links"]
        .as_array()
        .expect("bridge_links in summary.json");
    for (from, to) in [("a", "b"), ("b", "a")] {
        let link = links
            .iter()
            .find(|l| l["from"] == from && l["to"] == to)
            .unwrap_or_else(|| panic!("no {from} → {to} in {links:?}"));
        assert!(link["messages"].as_u64().unwrap() > 1000, "{link}");
        assert_eq!(link["lost"], 0, "{link}");
        let p50 = link["latency_p50_us"].as_f64().unwrap();
        let p99 = link["latency_p99_us"].as_f64().unwrap();
        assert!(p50 > 0.0 && p50 <= p99, "{link}");
    }
    assert!(
        leftovers_in_domains("t-hosts").is_empty(),
        "{:?}",
        leftovers_in_domains("t-hosts")
    );
}

#[test]
fn two_hosts_in_realtime_hold_rigidity() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rt");
    let (mut a, mut b) = start_two_hosts(
        "t-hosts-rt",
        &out,
        &["--mode", "realtime", "--duration", "8"],
    );
    let status = a.wait(Duration::from_secs(120));
    assert!(status.success(), "{}", a.output());
    let status = b.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", b.output());
    let s = a.summary();
    assert_eq!(s["completed"], true);
    assert!(
        s["lambda7_min"].as_f64().unwrap() > s["lambda_min"].as_f64().unwrap(),
        "{s}"
    );
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["failures"].as_array().map_or(0, Vec::len), 0, "{s}");
    let links = s["bridge_links"].as_array().expect("bridge_links");
    assert_eq!(links.len(), 2, "{links:?}");
    assert!(links.iter().all(|l| l["lost"] == 0), "{links:?}");
    assert!(leftovers_in_domains("t-hosts-rt").is_empty());
}

#[test]
fn a_killed_bridge_ends_the_run_on_both_hosts_with_its_reason() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("kill");
    let (mut a, mut b) = start_two_hosts("t-hosts-kill", &out, &["--duration", "300"]);
    let bridge_a = a.bridge_pid();
    // The remote agents' proxies are here; the run is under way once rows are flushed.
    assert_eq!(node_pid("t-hosts-kill", "a", "agent-5"), bridge_a);
    let rigidity = out.join("rigidity.csv");
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::read_to_string(&rigidity).map_or(0, |t| t.lines().count()) < 2
        && Instant::now() < deadline
    {
        thread::sleep(Duration::from_millis(50));
    }
    signal(bridge_a, "-KILL");
    let killed = Instant::now();
    // World-sim sees the remote agents' proxies die, ends the run and writes its files.
    let status = a.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(3), "{}", a.output());
    assert!(
        a.output().contains("behind bridge-a") && a.output().contains("is gone"),
        "{}",
        a.output()
    );
    let s = a.summary();
    assert!(
        s["exit_reason"].as_str().unwrap().contains("died"),
        "{}",
        s["exit_reason"]
    );
    // The other host: its bridge misses the heartbeats, its agents their world-sim.
    let status = b.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "{}", b.output());
    assert!(
        b.output().contains("lost the bridge of host \"a\""),
        "{}",
        b.output()
    );
    assert!(b.output().contains("world-sim is gone"), "{}", b.output());
    assert!(
        killed.elapsed() < Duration::from_secs(30),
        "{:?}",
        killed.elapsed()
    );
    assert!(
        leftovers_in_domains("t-hosts-kill").is_empty(),
        "{:?}",
        leftovers_in_domains("t-hosts-kill")
    );
}

/// A bare `swarm-bridge` (no world-sim, no agents) of host `host` joining `run_id` at
/// `endpoint`, with its stderr lines collected.
fn bare_bridge(
    run_id: &str,
    host: &str,
    endpoint: &str,
    extra: &[&str],
) -> (Children, Arc<Mutex<Vec<String>>>) {
    let mut child = Command::new(root().join("target/release/swarm-bridge"))
        .arg("--config")
        .arg(config())
        .args([
            "--run-id",
            run_id,
            "--domain",
            host,
            "--host",
            host,
            "--no-world",
        ])
        .args(["--connect", endpoint, "--log-level", "info"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm-bridge");
    let lines = Arc::new(Mutex::new(Vec::new()));
    let stderr = child.stderr.take().unwrap();
    let collected = lines.clone();
    thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            collected.lock().unwrap().push(line);
        }
    });
    (Children(vec![child]), lines)
}

/// Who may join a run, without a list of its hosts: a third launcher (host c) claiming
/// agent 3, which host b holds, is refused by name and ends; a bare bridge (host d) that
/// joins and is then killed held nothing of the run. Neither touches it: the run ends
/// normally on both hosts, bit for bit the run of `swarm sim`.
#[test]
fn an_intruding_launcher_and_a_killed_bare_bridge_leave_the_run_alone() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("intruded");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let flags = ["--duration", "10"];
    let (mut a, mut b) = start_two_hosts_at("t-intruded", &out, &flags, &endpoint, &[], &[]);
    a.wait_for_rows(2);
    let mut c = Launch::start_agents_only(
        "t-intruded",
        &out,
        &[
            &flags[..],
            &[
                "--agents",
                "3",
                "--domain",
                "c",
                "--bridge-connect",
                &endpoint,
            ],
        ]
        .concat(),
    );
    // Host d holds proxies of the run's nodes once it hears them: it joined.
    let (mut d, d_lines) = bare_bridge("t-intruded", "d", &endpoint, &[]);
    let deadline = Instant::now() + Duration::from_secs(30);
    while !d_lines
        .lock()
        .unwrap()
        .iter()
        .any(|l| l.contains("remote node: holding its proxy"))
    {
        assert!(Instant::now() < deadline, "{:?}", d_lines.lock().unwrap());
        thread::sleep(Duration::from_millis(20));
    }
    // The line comes as the bridge creates the proxies: a kill -9 in the middle of
    // creating an iceoryx2 node leaves a half-made node nobody can remove.
    thread::sleep(Duration::from_secs(1));
    signal(d.0[0].id() as i32, "-KILL");
    d.0[0].wait().unwrap();
    let status = c.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "{}", c.output());
    assert!(
        c.output().contains("refused this host (c): agent 3"),
        "{}",
        c.output()
    );
    assert!(
        a.output()
            .contains("refused host c: agent 3 is already held by host b"),
        "{}",
        a.output()
    );
    let status = a.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", a.output());
    let status = b.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", b.output());
    for output in [a.output(), b.output()] {
        assert!(!output.contains("lost the bridge"), "{output}");
    }
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(!events.contains("died"), "{events}");
    let single = dir.path().join("single");
    run_in_process(&["duration=10"], &single);
    assert_same_files(
        &out,
        &single,
        &["rigidity.csv", "truth.csv", "agents.csv", "events.csv"],
        "an intruded run",
    );
    // What kill -9 left of host d, removed as the next launch in its domain would.
    let d_run = wire::Run::in_domain("t-intruded", Some("d"), 0).unwrap();
    wire::cleanup(Some(&d_run.key())).unwrap();
    assert!(
        leftovers_in_domains("t-intruded").is_empty(),
        "{:?}",
        leftovers_in_domains("t-intruded")
    );
}

/// A run over QUIC with mutual TLS and the list of its hosts (`--bridge-peer`): bit for bit
/// the run of `swarm sim`. Host c, with a certificate of the run's authority but not on the
/// list, is refused by name and ends; host d, with a certificate of another authority,
/// never gets a session: nobody hears of it.
#[test]
fn over_mutual_tls_only_the_listed_hosts_with_the_runs_certificates_join() {
    let _guard = serial();
    let dir = tempfile::tempdir().unwrap();
    let (certs, foreign) = (dir.path().join("certs"), dir.path().join("foreign"));
    let swarm = root().join("target/release/swarm");
    for (out, hosts) in [(&certs, &["a", "b", "c"][..]), (&foreign, &["d"][..])] {
        let status = Command::new(&swarm)
            .args(["bridge", "certs", "--out", out.to_str().unwrap()])
            .args(hosts)
            .output()
            .unwrap();
        assert!(status.status.success(), "{status:?}");
    }
    let out = dir.path().join("tls");
    let endpoint = format!("quic/127.0.0.1:{}", free_port());
    let tls = certs.to_str().unwrap();
    let flags = ["--duration", "6", "--bridge-tls", tls];
    let (mut a, mut b) = start_two_hosts_at(
        "t-tls",
        &out,
        &flags,
        &endpoint,
        &["--bridge-peer", "b=3,4,5"],
        &["--bridge-peer", "a=world,0,1,2"],
    );
    a.wait_for_rows(2);
    let (mut d, d_lines) = bare_bridge(
        "t-tls",
        "d",
        &endpoint,
        &["--tls", foreign.to_str().unwrap()],
    );
    let (mut c, c_lines) = bare_bridge("t-tls", "c", &endpoint, &["--tls", tls, "--agents", "3"]);
    let c_status =
        wait_child(&mut c.0[0], Duration::from_secs(60)).expect("host c refused in 60 s");
    let c_said = c_lines.lock().unwrap().join("\n");
    assert_eq!(c_status.code(), Some(1), "{c_said}");
    assert!(
        c_said.contains("refused this host (c): not one of the run's hosts"),
        "{c_said}"
    );
    let status = a.wait(Duration::from_secs(300));
    assert!(status.success(), "{}", a.output());
    let status = b.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", b.output());
    assert!(
        a.output()
            .contains("refused host c: not one of the run's hosts (b)"),
        "{}",
        a.output()
    );
    // Host d tried all along and was never admitted to a session: no node of the run
    // reached it, and nobody heard of it.
    assert!(
        d.0[0].try_wait().unwrap().is_none(),
        "{:?}",
        d_lines.lock().unwrap()
    );
    signal(d.0[0].id() as i32, "-TERM");
    wait_child(&mut d.0[0], Duration::from_secs(30)).expect("host d stops on SIGTERM");
    let d_said = d_lines.lock().unwrap().join("\n");
    assert!(!d_said.contains("remote node"), "{d_said}");
    for output in [a.output(), b.output()] {
        assert!(
            !output.contains("host d") && !output.contains("host=\"d\""),
            "{output}"
        );
    }
    let single = dir.path().join("single");
    run_in_process(&["duration=6"], &single);
    assert_same_files(
        &out,
        &single,
        &["rigidity.csv", "truth.csv", "agents.csv", "events.csv"],
        "a run over mutual TLS",
    );
    let s = a.summary();
    let links = s["bridge_links"].as_array().expect("bridge_links");
    assert_eq!(links.len(), 2, "only a and b: {links:?}");
    assert!(
        leftovers_in_domains("t-tls").is_empty(),
        "{:?}",
        leftovers_in_domains("t-tls")
    );
}
