//! A run directory read back: its CSVs loaded with clear errors, the summary recomputed
//! from them, and the paper's figures (7–12) plus a top view and the λ8 − λ7 gap drawn as
//! PNG and SVG. `swarm report RUN_DIR` and the end of every run call [`report`].

mod data;
mod plots;
mod recompute;

pub use data::{InstantInputOwned, ReportError, RunData, Table, Weights};
pub use plots::{FIGURES, draw_all};
pub use recompute::recompute_summary;

use std::path::Path;

/// Loads `dir`, rewrites its plots and returns the summary recomputed from the CSVs.
pub fn report(dir: &Path) -> Result<rundir::Summary, ReportError> {
    let data = RunData::load(dir)?;
    draw_all(&data, dir)?;
    recompute_summary(&data)
}
