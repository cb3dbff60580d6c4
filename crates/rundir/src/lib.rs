//! The run directory, in one place: what each file holds ([`schema`]), the figures and
//! how they are computed ([`metrics`], [`Summary`]), `meta.json` ([`Meta`]), and the
//! [`Recorder`] that writes them all on a writer thread. The in-process driver and
//! world-sim record through it; `swarm report` reads back with the same schema and
//! recomputes the summary with the same formulas.

mod mcap_log;
mod meta;
pub mod metrics;
mod recorder;
pub mod schema;
mod summary;
mod table;

use std::path::{Path, PathBuf};

pub use mcap_log::MCAP_CHANNELS;
pub use meta::{ExitReason, Meta, default_run_dir, utc_iso, utc_stamp};
pub use recorder::Recorder;
pub use summary::{MessageStats, RunCounts, Summary, mean, percentile};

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
}

impl RunDirError {
    pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.to_owned(),
            source,
        }
    }
}
