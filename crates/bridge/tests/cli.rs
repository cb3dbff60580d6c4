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
