//! A run directory read back: its CSVs loaded with clear errors, the summary recomputed
//! from them, and the paper's figures (7–12) plus a top view and the λ8 − λ7 gap drawn as
//! PNG and SVG, and `report.html`, one self-contained page with all of it. `swarm report
//! RUN_DIR` and the end of every run call [`report`].

mod data;
mod html;
mod plots;
mod recompute;

pub use data::{InstantInputOwned, ReportError, RunData, Table, Weights};
pub use html::{REPORT_HTML, write_html};
pub use plots::{FIGURES, draw_all};
pub use recompute::recompute_summary;

use std::path::Path;

/// Loads `dir`, rewrites its plots and `report.html` and returns the summary recomputed
/// from the CSVs. The page shows the run's own `summary.json` when it has one (the
/// recomputed one agrees with it to rounding; a test holds that), else the recomputed one.
pub fn report(dir: &Path) -> Result<rundir::Summary, ReportError> {
    let data = RunData::load(dir)?;
    draw_all(&data, dir)?;
    let summary = recompute_summary(&data)?;
    write_html(dir, &data, data.live_summary.as_ref().unwrap_or(&summary))?;
    Ok(summary)
}
