//! Many in-process runs at a time: the machinery of `swarm batch` (seeds and suites) and
//! of the Python package's `batch`.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rundir::{RunEnd, Summary};
use serde::{Deserialize, Serialize};

/// How one run of a batch ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Completed, and its summary names no failure.
    Sound,
    /// Completed with a failure (rigidity lost, a collision, ...).
    Unsound,
    /// Its state stopped being finite.
    Diverged,
    /// Ended early (Ctrl-C).
    Stopped,
    /// It could not run, or wrote no summary.
    Error,
    /// The batch was stopped before it started.
    NotStarted,
}

impl RunStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Sound => "sound",
            Self::Unsound => "unsound",
            Self::Diverged => "diverged",
            Self::Stopped => "stopped",
            Self::Error => "error",
            Self::NotStarted => "not_started",
        }
    }

    /// How a run that wrote its summary ended.
    pub fn of(summary: &Summary) -> Self {
        if summary.exit == RunEnd::Diverged {
            Self::Diverged
        } else if !summary.completed {
            Self::Stopped
        } else if summary.failures.is_empty() {
            Self::Sound
        } else {
            Self::Unsound
        }
    }
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One run of a batch: `scenario` (checked) in `dir`, quietly, until it ends or `stop`
/// is raised. Its status and summary (a diverged run writes its summary too), or why it
/// left none.
pub fn run_one(
    scenario: &scenario::Scenario,
    dir: &Path,
    stop: &AtomicBool,
) -> Result<(RunStatus, Summary), String> {
    let result = crate::run(scenario, &crate::RunOptions::quiet(dir, stop));
    let summary = match result {
        Ok(s) => Some(s),
        Err(_) => std::fs::read_to_string(dir.join(rundir::schema::SUMMARY_JSON))
            .ok()
            .and_then(|t| serde_json::from_str::<Summary>(&t).ok()),
    };
    summary
        .map(|s| (RunStatus::of(&s), s))
        .ok_or_else(|| "the run wrote no summary".to_owned())
}

/// Runs `run(k)` for every k in `0..count`, in order, `jobs` at a time, until `stop` is
/// raised; `done` sees each row as it finishes, on the thread that ran it (a failure
/// stops the rest and is returned). Returns every row by k; `None` for one never started.
pub fn run_parallel<R: Send, E: Send>(
    count: usize,
    jobs: usize,
    stop: &AtomicBool,
    run: impl Fn(usize) -> R + Sync,
    done: impl Fn(&R) -> Result<(), E> + Sync,
) -> Result<Vec<Option<R>>, E> {
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<R>>> = Mutex::new((0..count).map(|_| None).collect());
    let failed: Mutex<Option<E>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(count) {
            scope.spawn(|| {
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= count {
                        break;
                    }
                    let row = run(k);
                    if let Err(e) = done(&row) {
                        failed.lock().unwrap().get_or_insert(e);
                        stop.store(true, Ordering::Relaxed);
                    }
                    rows.lock().unwrap()[k] = Some(row);
                }
            });
        }
    });
    if let Some(e) = failed.into_inner().unwrap() {
        return Err(e);
    }
    Ok(rows.into_inner().unwrap())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_is_run_once_in_its_place_and_a_failure_stops_the_rest() {
        let stop = AtomicBool::new(false);
        let rows = run_parallel(50, 3, &stop, |k| k * k, |_| Ok::<(), ()>(())).unwrap();
        assert_eq!(
            rows,
            (0..50).map(|k| Some(k * k)).collect::<Vec<_>>(),
            "every row, by k"
        );
        let stop = AtomicBool::new(false);
        let failed = run_parallel(
            50,
            1,
            &stop,
            |k| k,
            |&k| if k == 3 { Err(k) } else { Ok(()) },
        );
        assert_eq!(failed, Err(3));
        assert!(stop.load(Ordering::Relaxed));
    }

    #[test]
    fn statuses_read_as_the_batch_files_spell_them() {
        for status in [
            RunStatus::Sound,
            RunStatus::Unsound,
            RunStatus::Diverged,
            RunStatus::Stopped,
            RunStatus::Error,
            RunStatus::NotStarted,
        ] {
            let json = serde_json::to_string(&status).unwrap();
            assert_eq!(json, format!("\"{status}\""));
            assert_eq!(serde_json::from_str::<RunStatus>(&json).unwrap(), status);
        }
    }
}
