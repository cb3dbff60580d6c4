//! `swarm batch DIR`: every scenario of a directory once, in parallel; one row per
//! scenario in `suite.csv` (as each finishes), `suite_summary.json` and `suite.html`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::batch_cmd::{claim_batch_dir, create_csv, run_parallel};
use sim::batch::RunStatus;

pub const SUITE_CSV: &str = "suite.csv";
pub const SUITE_SUMMARY: &str = "suite_summary.json";
pub const SUITE_HTML: &str = "suite.html";

pub struct SuiteArgs<'a> {
    pub dir: &'a Path,
    pub overrides: Vec<String>,
    pub jobs: Option<usize>,
    pub out: Option<PathBuf>,
    pub force: bool,
    pub keep_runs: bool,
}

/// One scenario's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteRow {
    pub name: String,
    /// Family, size, room and motion, for a scenario named as `swarm generate` names them.
    pub family: Option<String>,
    pub n: usize,
    pub room: Option<String>,
    pub motion: Option<String>,
    pub seed: u64,
    /// sound, unsound, diverged, stopped, error or not_started.
    pub status: RunStatus,
    pub failures: Vec<rundir::Failure>,
    pub lambda7_min: f64,
    pub lambda_min: f64,
    pub lambda7_min_over_min: f64,
    pub oscillation_median: f64,
    pub e_lambda_rel_mean: f64,
    pub e_lambda_rel_p95: f64,
    pub certificate_coverage: f64,
    pub certificate_ratio_median: f64,
    /// The first logged instant with e_λ / λ7 under 5 %, s.
    pub e_lambda_converged_s: f64,
    pub min_pair_distance: f64,
    pub min_clearance: f64,
    pub collisions: u64,
    /// Centroid displacement over the run, metres.
    pub progress_m: f64,
    /// The centroid's displacement over the operated robots' mean displacement.
    pub follow_ratio: f64,
    /// The run's page, relative to the suite directory.
    pub report: Option<String>,
    pub error: Option<String>,
}

pub fn run(args: &SuiteArgs) -> Result<u8> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(args.dir)
        .with_context(|| format!("read {}", args.dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        bail!(
            "{}: no *.toml scenario in the directory",
            args.dir.display()
        );
    }
    // Every scenario is checked before any run starts: bad input fails at once, by name.
    let mut scenarios = Vec::with_capacity(files.len());
    for path in &files {
        let (scenario, _) = sim::load_checked(path, &args.overrides)
            .with_context(|| format!("{}", path.display()))?;
        scenarios.push((stem(path), scenario));
    }
    let mut names: Vec<&String> = scenarios.iter().map(|(n, _)| n).collect();
    names.sort();
    names.dedup();
    if names.len() != scenarios.len() {
        bail!("{}: two scenario files share a name", args.dir.display());
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        bail!("--jobs 0: at least one run at a time");
    }
    let suite_name = stem(args.dir);
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => rundir::default_run_dir(&format!("{suite_name}-suite"), None),
    };
    claim_batch_dir(&out, args.force)?;
    let stop = cli_args::stop_flag()?;
    eprintln!(
        "swarm batch: suite {} ({} scenarios), {} at a time, directory {}",
        args.dir.display(),
        scenarios.len(),
        jobs.min(scenarios.len()),
        out.display()
    );
    let writer = create_csv(&out.join(SUITE_CSV), &CSV_HEADER)?;
    let rows = run_parallel(
        scenarios.len(),
        jobs,
        "scenarios",
        &stop,
        |k| {
            run_one(
                &scenarios[k].0,
                &scenarios[k].1,
                &out,
                &stop,
                args.keep_runs,
            )
        },
        |row| write_csv_row(&writer, row),
        |row| (row.status == RunStatus::Sound, describe(row)),
    )?;
    let rows: Vec<SuiteRow> = rows
        .into_iter()
        .zip(&scenarios)
        .map(|(row, (name, scenario))| row.unwrap_or_else(|| not_started(name, scenario)))
        .collect();
    let summary = SuiteSummary::new(&suite_name, &rows);
    let path = out.join(SUITE_SUMMARY);
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("write {}", path.display()))?;
    let path = out.join(SUITE_HTML);
    std::fs::write(&path, html(&summary)).with_context(|| format!("write {}", path.display()))?;
    outln!("{}", summary.line())?;
    outln!("suite directory: {} (open {SUITE_HTML})", out.display())?;
    Ok(if summary.sound == rows.len() {
        0
    } else if summary.errors > 0 {
        crate::EXIT_RUN_FAILED
    } else {
        rundir::EXIT_RUN_UNSOUND
    })
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "suite".to_owned())
}

/// `family-n-room-motion-sK`, as `swarm generate` names a scenario.
fn parse_generated(name: &str) -> Option<(String, String, String)> {
    let parts: Vec<&str> = name.split('-').collect();
    match parts.as_slice() {
        [family, n, room, motion, seed] if n.parse::<usize>().is_ok() && seed.starts_with('s') => {
            Some((family.to_string(), room.to_string(), motion.to_string()))
        }
        _ => None,
    }
}

fn blank_row(name: &str, scenario: &scenario::Scenario, status: RunStatus) -> SuiteRow {
    let parsed = parse_generated(name);
    SuiteRow {
        name: name.to_owned(),
        family: parsed.as_ref().map(|p| p.0.clone()),
        n: scenario.n(),
        room: parsed.as_ref().map(|p| p.1.clone()),
        motion: parsed.as_ref().map(|p| p.2.clone()),
        seed: scenario.seed,
        status,
        failures: Vec::new(),
        lambda7_min: f64::NAN,
        lambda_min: scenario.potential.lambda_min,
        lambda7_min_over_min: f64::NAN,
        oscillation_median: f64::NAN,
        e_lambda_rel_mean: f64::NAN,
        e_lambda_rel_p95: f64::NAN,
        certificate_coverage: f64::NAN,
        certificate_ratio_median: f64::NAN,
        e_lambda_converged_s: f64::NAN,
        min_pair_distance: f64::NAN,
        min_clearance: scenario.weights.min_clearance,
        collisions: 0,
        progress_m: f64::NAN,
        follow_ratio: f64::NAN,
        report: None,
        error: None,
    }
}

fn not_started(name: &str, scenario: &scenario::Scenario) -> SuiteRow {
    blank_row(name, scenario, RunStatus::NotStarted)
}

fn run_one(
    name: &str,
    scenario: &scenario::Scenario,
    out: &Path,
    stop: &std::sync::Arc<std::sync::atomic::AtomicBool>,
    keep_runs: bool,
) -> SuiteRow {
    let dir = out.join("runs").join(name);
    let mut row = blank_row(name, scenario, RunStatus::Error);
    let (status, summary) = match sim::batch::run_one(scenario, &dir, stop) {
        Ok(ended) => ended,
        Err(e) => {
            row.error = Some(e);
            return row;
        }
    };
    // The page links each run's report: the run's figures and page are written here.
    if report::report(&dir).is_ok() {
        row.report = Some(format!("runs/{name}/{}", report::REPORT_HTML));
    }
    row.status = status;
    row.failures = summary.failures.clone();
    row.lambda7_min = summary.lambda7_min;
    row.lambda7_min_over_min = summary.lambda7_min / summary.lambda_min;
    row.oscillation_median = summary.oscillation_median;
    row.e_lambda_rel_mean = summary.e_lambda_rel_mean;
    row.e_lambda_rel_p95 = summary.e_lambda_rel_p95;
    row.certificate_coverage = summary.certificate_coverage;
    row.certificate_ratio_median = summary.certificate_ratio_median;
    row.e_lambda_converged_s = summary.e_lambda_converged_s;
    row.min_pair_distance = summary.min_pair_distance;
    row.collisions = summary.collisions;
    row.progress_m = summary.centroid_displacement;
    row.follow_ratio = summary.follow_ratio;
    if row.status == RunStatus::Sound && !keep_runs {
        thin_out(&dir);
    }
    row
}

/// What a sound run keeps of its directory without `--keep-runs`: its page (which holds
/// every figure), its summary, config, metadata and events; the time series, the MCAP and
/// the figure files go (a 48-robot run's are a quarter of a gigabyte).
fn thin_out(dir: &Path) {
    const KEEP: [&str; 5] = [
        report::REPORT_HTML,
        rundir::schema::SUMMARY_JSON,
        rundir::schema::CONFIG_TOML,
        rundir::schema::META_JSON,
        rundir::schema::EVENTS_CSV,
    ];
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        if !KEEP.iter().any(|k| name == *k) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

const CSV_HEADER: [&str; 21] = [
    "name",
    "family",
    "n",
    "room",
    "motion",
    "seed",
    "status",
    "failures",
    "lambda7_min",
    "lambda_min",
    "lambda7_min_over_min",
    "oscillation_median",
    "e_lambda_rel_mean",
    "e_lambda_rel_p95",
    "certificate_coverage",
    "certificate_ratio_median",
    "e_lambda_converged_s",
    "min_pair_distance",
    "collisions",
    "progress_m",
    "follow_ratio",
];

fn write_csv_row(writer: &Mutex<csv::Writer<std::fs::File>>, r: &SuiteRow) -> Result<()> {
    let f = |x: f64| {
        if x.is_finite() {
            x.to_string()
        } else {
            String::new()
        }
    };
    let opt = |x: &Option<String>| x.clone().unwrap_or_default();
    let record = [
        r.name.clone(),
        opt(&r.family),
        r.n.to_string(),
        opt(&r.room),
        opt(&r.motion),
        r.seed.to_string(),
        r.status.to_string(),
        rundir::join_failures(&r.failures, ";"),
        f(r.lambda7_min),
        f(r.lambda_min),
        f(r.lambda7_min_over_min),
        f(r.oscillation_median),
        f(r.e_lambda_rel_mean),
        f(r.e_lambda_rel_p95),
        f(r.certificate_coverage),
        f(r.certificate_ratio_median),
        f(r.e_lambda_converged_s),
        f(r.min_pair_distance),
        r.collisions.to_string(),
        f(r.progress_m),
        f(r.follow_ratio),
    ];
    let mut writer = writer.lock().unwrap();
    writer.write_record(&record)?;
    // A row per finished run reaches the disk at once: Ctrl-C or a kill loses none.
    writer.flush()?;
    Ok(())
}

fn describe(r: &SuiteRow) -> String {
    match r.status {
        RunStatus::Error => format!("{}: error: {}", r.name, r.error.as_deref().unwrap_or("")),
        status => format!(
            "{}: {status}{} (lambda7 min / lambda_min {:.3}, oscillation {:.4}, e_lambda rel mean {:.2}%, min pair distance {:.2} m)",
            r.name,
            if r.failures.is_empty() {
                String::new()
            } else {
                format!(" [{}]", rundir::join_failures(&r.failures, ", "))
            },
            r.lambda7_min_over_min,
            r.oscillation_median,
            100.0 * r.e_lambda_rel_mean,
            r.min_pair_distance,
        ),
    }
}

/// `suite_summary.json`: the counts (which agree with the rows by construction) and the
/// rows, failures first.
#[derive(Debug, Serialize)]
pub struct SuiteSummary {
    pub suite: String,
    pub scenarios: usize,
    pub sound: usize,
    pub unsound: usize,
    pub diverged: usize,
    pub stopped: usize,
    pub errors: usize,
    pub not_started: usize,
    /// Among the runs that finished: the worst λ7 min / λmin, the worst oscillation
    /// median, the worst e_λ rel mean.
    pub worst_lambda7_min_over_min: f64,
    pub worst_oscillation_median: f64,
    pub worst_e_lambda_rel_mean: f64,
    pub rows: Vec<SuiteRow>,
}

impl SuiteSummary {
    fn new(suite: &str, rows: &[SuiteRow]) -> Self {
        let count = |s: RunStatus| rows.iter().filter(|r| r.status == s).count();
        let finite = |f: fn(&SuiteRow) -> f64| rows.iter().map(f).filter(|x| x.is_finite());
        let mut sorted = rows.to_vec();
        sorted.sort_by_key(|r| (r.status == RunStatus::Sound, r.name.clone()));
        Self {
            suite: suite.to_owned(),
            scenarios: rows.len(),
            sound: count(RunStatus::Sound),
            unsound: count(RunStatus::Unsound),
            diverged: count(RunStatus::Diverged),
            stopped: count(RunStatus::Stopped),
            errors: count(RunStatus::Error),
            not_started: count(RunStatus::NotStarted),
            worst_lambda7_min_over_min: finite(|r| r.lambda7_min_over_min).fold(f64::NAN, f64::min),
            worst_oscillation_median: finite(|r| r.oscillation_median).fold(f64::NAN, f64::max),
            worst_e_lambda_rel_mean: finite(|r| r.e_lambda_rel_mean).fold(f64::NAN, f64::max),
            rows: sorted,
        }
    }

    fn line(&self) -> String {
        format!(
            "{}: {} of {} scenarios sound; unsound {}, diverged {}, stopped {}, errors {}, not started {}; worst lambda7 min / lambda_min {:.3}, worst oscillation median {:.4}, worst e_lambda rel mean {:.2}%",
            self.suite,
            self.sound,
            self.scenarios,
            self.unsound,
            self.diverged,
            self.stopped,
            self.errors,
            self.not_started,
            self.worst_lambda7_min_over_min,
            self.worst_oscillation_median,
            100.0 * self.worst_e_lambda_rel_mean,
        )
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One page: the counts, then a table whose headers sort it (a few lines of script).
fn html(s: &SuiteSummary) -> String {
    let num = |x: f64, digits: usize| {
        if x.is_finite() {
            format!("{x:.digits$}")
        } else {
            "–".to_owned()
        }
    };
    let mut rows = String::new();
    for r in &s.rows {
        let name = match &r.report {
            Some(link) => format!("<a href=\"{}\">{}</a>", escape(link), escape(&r.name)),
            None => escape(&r.name),
        };
        let class = if r.status == RunStatus::Sound {
            "ok"
        } else {
            "bad"
        };
        rows.push_str(&format!(
            "<tr class=\"{class}\"><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(r.family.as_deref().unwrap_or("")),
            r.n,
            escape(r.room.as_deref().unwrap_or("")),
            escape(r.motion.as_deref().unwrap_or("")),
            r.status,
            escape(&rundir::join_failures(&r.failures, ", ")),
            num(r.lambda7_min_over_min, 3),
            num(r.oscillation_median, 4),
            num(100.0 * r.e_lambda_rel_mean, 2),
            num(r.min_pair_distance, 2),
            num(r.progress_m, 2),
            num(r.follow_ratio, 2),
        ));
    }
    format!(
        r#"<!doctype html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; }}
table {{ border-collapse: collapse; }}
th, td {{ border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }}
td:first-child, th:first-child {{ text-align: left; }}
th {{ cursor: pointer; background: #eee; }}
tr.bad {{ background: #fdd; }}
</style></head><body>
<h1>Suite {title}</h1>
<p>{line}</p>
<p>Sound: true λ7 above λmin throughout, no collision, the estimate finite. Click a header to sort.</p>
<table id="suite"><thead><tr><th>scenario</th><th>family</th><th>n</th><th>room</th><th>motion</th><th>status</th><th>failures</th><th>λ7 min / λmin</th><th>oscillation median</th><th>e_λ rel mean (%)</th><th>min pair distance (m)</th><th>progress (m)</th><th>follow ratio</th></tr></thead>
<tbody>
{rows}</tbody></table>
<script>
document.querySelectorAll('#suite th').forEach((th, col) => th.addEventListener('click', () => {{
  const body = document.querySelector('#suite tbody');
  const rows = Array.from(body.rows);
  const key = r => {{ const t = r.cells[col].innerText; const x = parseFloat(t); return isNaN(x) ? t : x; }};
  const up = th.dataset.up !== '1';
  th.dataset.up = up ? '1' : '0';
  rows.sort((a, b) => {{ const p = key(a), q = key(b); return (p > q ? 1 : p < q ? -1 : 0) * (up ? 1 : -1); }});
  rows.forEach(r => body.appendChild(r));
}}));
</script>
</body></html>
"#,
        title = escape(&s.suite),
        line = escape(&s.line()),
    )
}
