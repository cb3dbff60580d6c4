//! The launch's processes once started: one waiter thread per child, stop requests
//! forwarded by PID, deaths reported, scripted restarts, the end of the agents after
//! world-sim's, and the launch's exit status.

use std::fmt;
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};

/// How long agents may take to leave after world-sim has ended the run.
const AGENT_GRACE: Duration = Duration::from_secs(5);
/// When agents still running after world-sim's end (and a SIGTERM) are killed.
const KILL_AFTER: Duration = Duration::from_millis(5500);

/// What a process of the launch is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    WorldSim,
    Agent(usize),
    Bridge,
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WorldSim => f.write_str("world-sim"),
            Self::Agent(i) => write!(f, "agent {i}"),
            Self::Bridge => f.write_str("swarm-bridge"),
        }
    }
}

/// A started process and its role.
pub(super) struct Process {
    pub role: Role,
    child: Option<Child>,
    pub pid: u32,
    pub status: Option<ExitStatus>,
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        libc::SIGHUP => "HUP",
        libc::SIGINT => "INT",
        libc::SIGQUIT => "QUIT",
        libc::SIGABRT => "ABRT",
        libc::SIGKILL => "KILL",
        libc::SIGSEGV => "SEGV",
        libc::SIGPIPE => "PIPE",
        libc::SIGTERM => "TERM",
        libc::SIGBUS => "BUS",
        libc::SIGSTOP => "STOP",
        _ => "?",
    }
}

pub(super) fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(signal)) => {
            format!("was killed by signal {signal} ({})", signal_name(signal))
        }
        _ => "ended".to_owned(),
    }
}

/// Sends `signal` to a child by its PID (never by name), if it is still running.
fn send(process: &Process, signal: i32) {
    if process.status.is_none() {
        // Safety: kill(2) on a PID this process spawned, while its exit is not yet
        // recorded. The waiter thread may have reaped it just now (the status is on its way
        // through the channel); Linux hands out PIDs in sequence, so reuse within that
        // moment is practically excluded.
        unsafe {
            libc::kill(process.pid as libc::pid_t, signal);
        }
    }
}

fn send_all(processes: &[Process], signal: i32) {
    for p in processes {
        send(p, signal);
    }
}

/// Starts every command in order; if one fails to start, the ones started are killed
/// and reaped.
pub(super) fn spawn_all(commands: Vec<(Role, Command)>) -> Result<Vec<Process>> {
    let mut processes: Vec<Process> = Vec::with_capacity(commands.len());
    for (role, mut command) in commands {
        match command.spawn() {
            Ok(child) => processes.push(Process {
                role,
                pid: child.id(),
                child: Some(child),
                status: None,
            }),
            Err(e) => {
                send_all(&processes, libc::SIGKILL);
                for p in processes.iter_mut() {
                    if let Some(child) = p.child.as_mut() {
                        let _ = child.wait();
                    }
                }
                return Err(anyhow!("start {role}: {e}"));
            }
        }
    }
    Ok(processes)
}

type Exit = (usize, std::io::Result<ExitStatus>);

/// The supervisor's state between two exits.
struct Supervisor<'a> {
    processes: &'a mut Vec<Process>,
    has_world: bool,
    done: mpsc::Sender<Exit>,
    stopping: bool,
    agent_failure: Option<u8>,
    world_done_at: Option<Instant>,
    /// Without world-sim here, the bridge is the only way to it: once it failed, the
    /// agents cannot reach the run (those that had seen world-sim notice at once).
    bridge_failed_at: Option<Instant>,
    terminated: bool,
}

/// A thread that blocks in wait(2) for process `k` and reports its exit on `done`.
fn watch(done: &mpsc::Sender<Exit>, k: usize, p: &mut Process) {
    let mut child = p.child.take().expect("spawned");
    let done = done.clone();
    std::thread::spawn(move || {
        let status = child.wait();
        let _ = done.send((k, status));
    });
}

impl Supervisor<'_> {
    fn stop_all(&mut self) {
        self.stopping = true;
        send_all(self.processes, libc::SIGTERM);
    }

    /// What time alone decides: a stop request, agents cut off from world-sim by their
    /// bridge's end, agents still running after world-sim's end.
    fn on_time(&mut self, stop: &AtomicBool) {
        if stop.load(Ordering::Relaxed) && !self.stopping {
            self.stop_all();
        }
        if let Some(at) = self.bridge_failed_at
            && !self.stopping
            && at.elapsed() > AGENT_GRACE
        {
            eprintln!(
                "launch: the agents cannot reach world-sim without the bridge: stopping them"
            );
            self.agent_failure.get_or_insert(1);
            self.stop_all();
        }
        // World-sim is done: the agents have its shutdown; those still running after the
        // grace period are ended by PID.
        if let Some(at) = self.world_done_at {
            if !self.terminated && at.elapsed() > AGENT_GRACE {
                self.terminated = true;
                send_all(self.processes, libc::SIGTERM);
            } else if self.terminated && at.elapsed() > KILL_AFTER {
                send_all(self.processes, libc::SIGKILL);
            }
        }
    }

    /// Process `k` ended with `status`.
    fn on_exit(
        &mut self,
        k: usize,
        status: ExitStatus,
        respawn: &mut dyn FnMut(usize) -> Option<Command>,
    ) {
        self.processes[k].status = Some(status);
        let role = self.processes[k].role;
        let pid = self.processes[k].pid;
        if role == Role::WorldSim {
            self.world_done_at = Some(Instant::now());
            // A failed world-sim sent no shutdown the agents can rely on.
            if !status.success() && !self.terminated {
                self.terminated = true;
                send_all(self.processes, libc::SIGTERM);
            }
            return;
        }
        let restart = match role {
            Role::Agent(i) if !self.stopping && self.world_done_at.is_none() => {
                status.code().is_none().then(|| respawn(i)).flatten()
            }
            _ => None,
        };
        if let Some(command) = restart {
            eprintln!(
                "launch: {role} (pid {pid}) {}: starting it again (scripted restart)",
                describe(&status)
            );
            self.restart(role, command);
        } else if !self.stopping && !status.success() {
            eprintln!("launch: {role} (pid {pid}) {}", describe(&status));
            if role == Role::Bridge {
                // World-sim and the agents notice the remote processes gone (the
                // bridge's proxies) and end the run themselves, with its reason; agents
                // that never saw world-sim are stopped after a grace period.
                if !self.has_world {
                    self.bridge_failed_at = Some(Instant::now());
                }
            } else if let Some(code) = status.code()
                && self.world_done_at.is_none()
            {
                // An agent that refused its input or failed ends the run: world-sim
                // would otherwise wait for it.
                self.agent_failure.get_or_insert(code.clamp(1, 255) as u8);
                self.stop_all();
            }
        }
    }

    fn restart(&mut self, role: Role, mut command: Command) {
        match command.spawn() {
            Ok(child) => {
                let mut p = Process {
                    role,
                    pid: child.id(),
                    child: Some(child),
                    status: None,
                };
                watch(&self.done, self.processes.len(), &mut p);
                eprintln!("launch: {} restarted (pid {})", p.role, p.pid);
                self.processes.push(p);
            }
            Err(e) => eprintln!("launch: restart {role}: {e}"),
        }
    }

    /// The launch's exit status once every process is gone.
    fn status(&self, stop: &AtomicBool) -> u8 {
        if !self.has_world {
            let died = self
                .processes
                .iter()
                .any(|p| p.status.is_some_and(|s| s.code().is_none()));
            return self
                .agent_failure
                .unwrap_or(if stop.load(Ordering::Relaxed) {
                    4
                } else if died {
                    3
                } else {
                    0
                });
        }
        match (
            self.agent_failure,
            self.processes[0].status.and_then(|s| s.code()),
        ) {
            (Some(code), _) => code,
            (None, Some(code)) => code.clamp(0, 255) as u8,
            // World-sim killed by a signal: the run failed.
            (None, None) => 1,
        }
    }
}

/// Waits for every process (a thread per child blocks in wait(2)), forwards a stop
/// request, reports agents that end abnormally, and ends the agents once world-sim (when
/// `has_world`, `processes[0]`) is done. Returns the launch's exit status: world-sim's, or
/// without it 0 when every agent ended well, else the first failure's (3 for a death by a
/// signal, as world-sim says when an agent died).
pub(super) fn supervise(
    processes: &mut Vec<Process>,
    has_world: bool,
    stop: &AtomicBool,
    respawn: &mut dyn FnMut(usize) -> Option<Command>,
) -> u8 {
    let (done, exits) = mpsc::channel();
    for (k, p) in processes.iter_mut().enumerate() {
        watch(&done, k, p);
    }
    let mut s = Supervisor {
        processes,
        has_world,
        done,
        stopping: false,
        agent_failure: None,
        world_done_at: None,
        bridge_failed_at: None,
        terminated: false,
    };
    while !s.processes.iter().all(|p| p.status.is_some()) {
        s.on_time(stop);
        match exits.recv_timeout(Duration::from_millis(100)) {
            Ok((k, status)) => {
                let status = status.unwrap_or_else(|_| {
                    use std::os::unix::process::ExitStatusExt;
                    ExitStatus::from_raw(1 << 8)
                });
                s.on_exit(k, status, respawn);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    if let Some(at) = s.world_done_at {
        eprintln!(
            "launch: every process gone {:.2} s after world-sim ended",
            at.elapsed().as_secs_f64()
        );
    }
    s.status(stop)
}
