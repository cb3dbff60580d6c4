//! The harness of the multi-process tests (`tests/`): `scripts/launch.sh` as a user runs
//! it, the in-process run to compare with, and helpers that find processes by the PIDs
//! the launcher prints, never by name. Tests run one at a time ([`serial`]: they share
//! the machine's two cores) and every wait has a timeout.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::thread;
use std::time::{Duration, Instant};

static SERIAL: Mutex<()> = Mutex::new(());
static BUILT: OnceLock<()> = OnceLock::new();

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

pub fn config() -> PathBuf {
    root().join("configs/paper-six-quadrotors.toml")
}

/// One test at a time; the release binaries built once.
pub fn serial() -> MutexGuard<'static, ()> {
    let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    BUILT.get_or_init(|| {
        // The whole workspace with its test targets: the same features, so the same
        // compiled crates, as the `cargo test --release --workspace` that runs these tests.
        // Building only the five binaries' packages resolves other features and compiles
        // half the dependency graph again (zenoh, iceoryx2, parry: minutes on two cores).
        let mut child = Command::new(env!("CARGO"))
            .args([
                "build",
                "--release",
                "--quiet",
                "--workspace",
                "--bins",
                "--tests",
            ])
            .current_dir(root())
            .spawn()
            .expect("cargo build");
        let status =
            wait_child(&mut child, Duration::from_secs(1800)).expect("release build within 30 min");
        assert!(status.success(), "release build failed");
    });
    guard
}

pub fn wait_child(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(status);
        }
        thread::sleep(Duration::from_millis(20));
    }
    None
}

pub struct Launch {
    pub child: Child,
    lines: Arc<Mutex<Vec<(Instant, String)>>>,
    pub run_id: String,
    pub out: PathBuf,
}

impl Launch {
    pub fn start(run_id: &str, out: &Path, flags: &[&str]) -> Self {
        Self::start_config(&config(), run_id, out, flags)
    }

    pub fn start_config(config: &Path, run_id: &str, out: &Path, flags: &[&str]) -> Self {
        let mut args = vec!["--run-id", run_id, "--out", out.to_str().unwrap()];
        args.extend(flags);
        Self::spawn(config, run_id, out, &args)
    }

    /// A launch of agents only (`--no-world`), joining the run `run_id`; `out` is the
    /// other launcher's run directory.
    pub fn start_agents_only(run_id: &str, out: &Path, flags: &[&str]) -> Self {
        let mut args = vec!["--run-id", run_id, "--no-world"];
        args.extend(flags);
        Self::spawn(&config(), run_id, out, &args)
    }

    pub fn spawn(config: &Path, run_id: &str, out: &Path, args: &[&str]) -> Self {
        let mut child = Command::new("bash")
            .arg(root().join("scripts/launch.sh"))
            .arg(config)
            .args(args)
            .env("RIGIDSWARM_NO_BUILD", "1")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn launch.sh");
        let lines = Arc::new(Mutex::new(Vec::new()));
        for stream in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let lines = lines.clone();
            thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    lines.lock().unwrap().push((Instant::now(), line));
                }
            });
        }
        Self {
            child,
            lines,
            run_id: run_id.to_owned(),
            out: out.to_owned(),
        }
    }

    /// When a line containing `needle` appeared, waiting up to `timeout`.
    pub fn wait_line(&self, needle: &str, timeout: Duration) -> Option<Instant> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some((t, _)) = self
                .lines
                .lock()
                .unwrap()
                .iter()
                .find(|(_, l)| l.contains(needle))
            {
                return Some(*t);
            }
            if Instant::now() > deadline {
                return None;
            }
            thread::sleep(Duration::from_millis(10));
        }
    }

    pub fn output(&self) -> String {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .map(|(_, l)| l.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// world-sim's and the agents' PIDs, from the launcher's "run … (pid …)" line.
    pub fn pids(&self) -> (i32, Vec<i32>) {
        self.wait_line("agents (pids", Duration::from_secs(60))
            .expect("launcher started the processes");
        let text = self.output();
        let line = text.lines().find(|l| l.contains("agents (pids")).unwrap();
        let ws = pid_after(line, "(pid ");
        let agents = line
            .split("(pids ")
            .nth(1)
            .unwrap()
            .split(')')
            .next()
            .unwrap()
            .split_whitespace()
            .map(|p| p.parse().unwrap())
            .collect();
        (ws, agents)
    }

    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        match wait_child(&mut self.child, timeout) {
            Some(status) => status,
            None => {
                let _ = self.child.kill();
                panic!("launch did not end within {timeout:?}:\n{}", self.output());
            }
        }
    }

    /// Waits until the run's rigidity.csv has `lines` lines (header included): the run is
    /// under way. Up to 60 s.
    pub fn wait_for_rows(&self, lines: usize) {
        let rigidity = self.out.join("rigidity.csv");
        let deadline = Instant::now() + Duration::from_secs(60);
        while std::fs::read_to_string(&rigidity).map_or(0, |t| t.lines().count()) < lines {
            assert!(Instant::now() < deadline, "no rows:\n{}", self.output());
            thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.out.join("summary.json"))
            .unwrap_or_else(|e| panic!("summary.json: {e}\n{}", self.output()));
        serde_json::from_str(&text).unwrap()
    }

    pub fn leftovers(&self) -> Vec<PathBuf> {
        let run = wire::Run::new(&self.run_id, 0).unwrap();
        wire::leftover_files(run.config(), &run.prefix())
    }

    /// The bridge's PID, from the launcher's "swarm-bridge (pid …)" line.
    pub fn bridge_pid(&self) -> i32 {
        self.wait_line("swarm-bridge (pid", Duration::from_secs(60))
            .unwrap_or_else(|| panic!("no bridge started:\n{}", self.output()));
        let text = self.output();
        let line = text
            .lines()
            .find(|l| l.contains("swarm-bridge (pid"))
            .unwrap();
        pid_after(line, "(pid ")
    }
}

/// Children started by a test, ended by PID and reaped when the test ends, also early:
/// SIGTERM first (a process then removes what it made), SIGKILL after 10 s.
pub struct Children(pub Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for child in &mut self.0 {
            if child.try_wait().ok().flatten().is_none() {
                let _ = Command::new("kill")
                    .args(["-TERM", &child.id().to_string()])
                    .status();
                if wait_child(child, Duration::from_secs(10)).is_none() {
                    let _ = child.kill();
                    let _ = child.wait();
                }
            }
        }
    }
}

/// The PID in `line` right after `marker`, up to the closing parenthesis.
fn pid_after(line: &str, marker: &str) -> i32 {
    line.split(marker)
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .and_then(|pid| pid.parse().ok())
        .unwrap_or_else(|| panic!("no PID after {marker:?} in {line:?}"))
}

/// The default scenario with `overrides`, in one process (`swarm sim`'s run), into `out`.
pub fn run_in_process(overrides: &[&str], out: &Path) -> rundir::Summary {
    run_config_in_process(&config(), overrides, out)
}

pub fn run_config_in_process(config: &Path, overrides: &[&str], out: &Path) -> rundir::Summary {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let (scenario, _) = sim::load_checked(config, &overrides).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    sim::run(&scenario, &sim::RunOptions::quiet(out, &stop)).unwrap()
}

/// The files are byte for byte the same in the multi-process and the in-process run.
pub fn assert_same_files(multi: &Path, single: &Path, files: &[&str], case: &str) {
    for file in files {
        let (a, b) = (
            std::fs::read(multi.join(file)).unwrap(),
            std::fs::read(single.join(file)).unwrap(),
        );
        assert!(
            a == b,
            "{case}: {file} differs between the multi-process and the in-process run"
        );
    }
}

/// `robot`'s reference x in `truth.csv` at the logged instants strictly inside (from, to).
pub fn reference_x(out: &Path, robot: usize, from: f64, to: f64) -> Vec<f64> {
    let truth = std::fs::read_to_string(out.join("truth.csv")).unwrap();
    let header: Vec<&str> = truth.lines().next().unwrap().split(',').collect();
    let name = format!("robot{robot}_ref_x_m");
    let col = header.iter().position(|h| *h == name).unwrap();
    truth
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| {
            let t: f64 = r[0].parse().unwrap();
            t > from && t < to
        })
        .map(|r| r[col].parse().unwrap())
        .collect()
}

pub fn alive(pid: i32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
        && !std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| s.contains(") Z "))
}

pub fn signal(pid: i32, sig: &str) {
    let status = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill {sig} {pid}");
}

pub fn exe_name(pid: i32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .unwrap_or_default()
        .trim()
        .to_owned()
}

/// `swarm report` reads a run directory back (every file a run writes, its own tools can
/// read).
pub fn report_reads(dir: &Path) {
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

/// Sends `sig` to agent 3 a little into a run (60 s unless `flags` set `--duration`).
pub fn signal_agent_mid_run(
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
pub fn kill_agent_mid_run(
    flags: &[&str],
    run_id: &str,
) -> (Launch, Instant, i32, tempfile::TempDir) {
    signal_agent_mid_run("-KILL", flags, run_id)
}

/// A TCP port of 127.0.0.1 nothing listens on (free when asked).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port on 127.0.0.1")
}
