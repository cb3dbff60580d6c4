//! The run directory, in one place: what each file holds ([`schema`]), the figures and
//! how they are computed ([`metrics`], [`Summary`]), `meta.json` ([`Meta`]), and the
//! writers of its tables and of `run.mcap` ([`table`], [`mcap_log`]). The recorder that
//! fills them during a run (`sim::Recorder`) reads the world; this crate does not, so
//! `swarm report`, which reads the files back with the same schema and recomputes the
//! summary with the same formulas, links no physics.

pub mod mcap_log;
pub mod meta;
pub mod metrics;
pub mod schema;
mod summary;
pub mod table;

use std::path::{Path, PathBuf};

pub use mcap_log::{
    ChannelSchema, LiveSink, MCAP_CHANNELS, SCENE_TOPIC, channel_schemas, combine_sinks,
};
pub use meta::{ExitReason, Meta, RunEnd, RunMode, default_run_dir, utc_iso, utc_stamp};
pub use summary::{
    BridgeLinkStats, ESTIMATE_DIVERGED_REL, EXIT_RUN_UNSOUND, Failure, MessageStats, RunCounts,
    Summary, join_failures, mean, percentile,
};

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Csv { path: PathBuf, source: csv::Error },
    #[error("{path}: {reason}")]
    Mcap { path: PathBuf, reason: String },
    #[error("the run diverged (non-finite state) at t = {time:.3} s; files written to {dir}")]
    Diverged { time: f64, dir: PathBuf },
    #[error("{dir}: {reason}")]
    Occupied { dir: PathBuf, reason: &'static str },
}

/// Makes `dir` ready for a new run without mixing its files with anything already there:
/// a missing or empty directory is used as is; an existing non-empty one is refused unless
/// `force`, and then only emptied when it is an earlier run directory (it holds
/// `config.toml` or `meta.json`), so that a mistyped `--out` never deletes other files.
pub fn claim_run_dir(dir: &Path, force: bool) -> Result<(), RunDirError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries.count(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(RunDirError::io(dir)(e)),
    };
    if entries == 0 {
        return Ok(());
    }
    if !force {
        return Err(RunDirError::Occupied {
            dir: dir.to_owned(),
            reason: "exists and is not empty; choose another --out, or pass --force to replace the earlier run in it",
        });
    }
    let is_run_dir = [schema::CONFIG_TOML, schema::META_JSON]
        .iter()
        .any(|f| dir.join(f).is_file());
    if !is_run_dir {
        return Err(RunDirError::Occupied {
            dir: dir.to_owned(),
            reason: "is not a run directory (no config.toml or meta.json); --force only replaces an earlier run",
        });
    }
    std::fs::remove_dir_all(dir).map_err(RunDirError::io(dir))?;
    std::fs::create_dir_all(dir).map_err(RunDirError::io(dir))
}

impl RunDirError {
    pub fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.to_owned(),
            source,
        }
    }
}
