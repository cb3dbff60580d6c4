//! `swarm-bridge` refuses bad input by name, with status 2, before it joins anything.

use std::process::Command;

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper-six-quadrotors.toml"
);

#[test]
fn bad_flags_are_refused_by_name_with_status_2() {
    for (flags, named) in [
        (&["--listen", "nonsense"][..], "not tcp/HOST:PORT"),
        (&["--connect", "tcp/host-without-port"][..], "not HOST:PORT"),
        (
            &["--listen", "tcp/127.0.0.1:0", "--agents", "1,9"][..],
            "--agents 9",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--host", "a/b"][..],
            "--host \"a/b\"",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--domain", "a.b"][..],
            "domain \"a.b\"",
        ),
        (&[][..], "--listen <ENDPOINT>|--connect <ENDPOINT>"),
        // Zenoh's TLS-over-TCP link is unsound under two-way traffic: QUIC instead.
        (
            &["--listen", "tls/127.0.0.1:0"][..],
            "eclipse-zenoh/zenoh#2557",
        ),
        (
            &["--listen", "quic/127.0.0.1:0"][..],
            "a quic/ endpoint needs --tls DIR",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--tls", "/nonexistent"][..],
            "--tls /nonexistent: /nonexistent/ca.pem",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--peer", "b"][..],
            "not HOST=SHARE",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--peer", "b=3,x"][..],
            "\"x\" is neither `world` nor a robot id",
        ),
        (
            &[
                "--listen",
                "tcp/127.0.0.1:0",
                "--agents",
                "0",
                "--peer",
                "b=3,4",
                "--peer",
                "c=4,5",
            ][..],
            "--peer c=4,5: agent 4 is also given to host b",
        ),
        (
            &[
                "--listen",
                "tcp/127.0.0.1:0",
                "--host",
                "a",
                "--peer",
                "a=3",
            ][..],
            "that is this host",
        ),
        (
            &["--listen", "tcp/127.0.0.1:0", "--peer", "b=world"][..],
            "world-sim is also given to host",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_swarm-bridge"))
            .args(["--config", CONFIG, "--run-id", "t-bridge-cli"])
            .args(flags)
            .output()
            .expect("spawn swarm-bridge");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(named), "{flags:?}: {stderr}");
    }
}

/// The certificates for a run: an authority and one pair per host, keys private, a
/// host's files never replaced unasked; and `--tls` with them wants the QUIC endpoint.
#[test]
fn certs_are_made_once_per_host_and_a_tls_bridge_wants_quic() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let certs = dir.path().join("certs");
    let bridge = env!("CARGO_BIN_EXE_swarm-bridge");
    let out = Command::new(bridge)
        .args([
            "certs",
            "--out",
            certs.to_str().unwrap(),
            "a",
            "b=10.0.0.2,b.lab",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for file in ["ca.pem", "ca.key", "a.pem", "a.key", "b.pem", "b.key"] {
        let mode = std::fs::metadata(certs.join(file))
            .unwrap_or_else(|e| panic!("{file}: {e}"))
            .permissions()
            .mode();
        if file.ends_with(".key") {
            assert_eq!(mode & 0o077, 0, "{file} is readable by others ({mode:o})");
        }
    }
    let again = Command::new(bridge)
        .args(["certs", "--out", certs.to_str().unwrap(), "a"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("a.key exists (--force replaces it)"),
        "{stderr}"
    );
    let none = Command::new(bridge)
        .args(["certs", "--out", "x"])
        .output()
        .unwrap();
    assert_eq!(none.status.code(), Some(2));
    let tcp = Command::new(bridge)
        .args([
            "--config",
            CONFIG,
            "--run-id",
            "t-bridge-cli",
            "--host",
            "a",
        ])
        .args([
            "--listen",
            "tcp/127.0.0.1:0",
            "--tls",
            certs.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&tcp.stderr);
    assert_eq!(tcp.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--tls is given, so use the quic/ endpoint (quic/127.0.0.1:0)"),
        "{stderr}"
    );
}

/// Listening on every interface without TLS lets any machine join: said at once.
#[test]
fn listening_beyond_loopback_without_tls_is_warned_about() {
    use std::io::{BufRead, BufReader};
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm-bridge"))
        .args([
            "--config",
            CONFIG,
            "--run-id",
            "t-bridge-warn",
            "--host",
            "w",
        ])
        .args(["--no-world", "--listen", &format!("tcp/0.0.0.0:{port}")])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let mut seen = Vec::new();
    let warned = loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) if line.contains("without TLS: any machine that reaches it") => break true,
            Ok(line) => seen.push(line),
            Err(_) => break false,
        }
    };
    // SIGTERM by its PID: it stops as on Ctrl-C and removes what it made.
    // SAFETY: kill(2) on the PID of a child not yet reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let status = child.wait().unwrap();
    assert!(warned, "no warning: {seen:?}");
    assert!(status.success(), "{status:?}");
    let run = wire::Run::new("t-bridge-warn", 0).unwrap();
    assert!(wire::leftover_files(run.config(), &run.prefix()).is_empty());
}
