//! `meta.json` (what produced a run directory), why a run ended, and run-directory names.

use std::path::{Path, PathBuf};

use serde::Serialize;

/// `meta.json`: what produced the run directory.
#[derive(Debug, Clone, Serialize)]
pub struct Meta {
    pub version: &'static str,
    pub git_commit: Option<&'static str>,
    pub scenario: String,
    pub seed: u64,
    pub mode: RunMode,
    pub run_id: Option<String>,
    /// Hash of the resolved `config.toml` every process of the run loaded.
    pub config_hash: String,
    pub host: String,
    pub start_utc: String,
    pub end_utc: Option<String>,
    pub exit_reason: Option<String>,
}

pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown".to_owned())
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExitReason {
    Completed,
    /// Stopped early on request (Ctrl-C).
    Stopped,
    /// A non-finite state appeared at this time.
    Diverged(f64),
    /// An agent process died and the run was ended (multi-process runs).
    AgentDied {
        agent: usize,
        time: f64,
    },
    /// A live agent sent no command for `waited_s` (lockstep's stall timeout).
    AgentStalled {
        agent: usize,
        time: f64,
        waited_s: f64,
    },
}

/// How a run was run (`meta.json`'s `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunMode {
    /// `swarm sim`: the whole team in one process.
    InProcess,
    /// `swarm launch`: one process per agent, world-sim waiting for every command.
    Lockstep,
    /// `swarm launch --mode realtime`: one process per agent, on the wall clock.
    Realtime,
}

/// How a run ended, as a kind (`summary.json`'s `exit`); `exit_reason` says it in words.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunEnd {
    Completed,
    Stopped,
    Diverged,
    AgentDied,
    AgentStalled,
    /// Not known: a run that ended without writing its summary (killed), rebuilt from its
    /// files, or a summary that does not say.
    #[default]
    Unknown,
}

impl ExitReason {
    /// Its kind.
    pub fn end(&self) -> RunEnd {
        match self {
            Self::Completed => RunEnd::Completed,
            Self::Stopped => RunEnd::Stopped,
            Self::Diverged(_) => RunEnd::Diverged,
            Self::AgentDied { .. } => RunEnd::AgentDied,
            Self::AgentStalled { .. } => RunEnd::AgentStalled,
        }
    }

    pub fn describe(&self) -> String {
        match self {
            Self::Completed => "completed".to_owned(),
            Self::Stopped => "stopped".to_owned(),
            Self::Diverged(t) => format!("diverged at t = {t:.3} s"),
            Self::AgentDied { agent, time } => format!("agent {agent} died at t = {time:.3} s"),
            Self::AgentStalled {
                agent,
                time,
                waited_s,
            } => {
                format!("agent {agent} stalled at t = {time:.3} s: no command for {waited_s:.1} s")
            }
        }
    }
}

/// UTC date and time of now: (year, month, day, hour, minute, second).
fn utc_now() -> (i64, i64, i64, i64, i64, i64) {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day, rem / 3600, rem % 3600 / 60, rem % 60)
}

/// `YYYYMMDDTHHMMSSZ` of now, for run directory names.
pub fn utc_stamp() -> String {
    let (y, mo, d, h, mi, s) = utc_now();
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

/// `YYYY-MM-DDTHH:MM:SSZ` of now.
pub fn utc_iso() -> String {
    let (y, mo, d, h, mi, s) = utc_now();
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// `runs/<scenario>-<UTC timestamp>[-<run id>]/`.
pub fn default_run_dir(scenario: &str, run_id: Option<&str>) -> PathBuf {
    let mut name = format!("{scenario}-{}", utc_stamp());
    if let Some(id) = run_id {
        name.push('-');
        name.push_str(id);
    }
    Path::new("runs").join(name)
}
