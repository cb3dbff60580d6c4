//! `swarm batch`: one scenario over many seeds, in parallel, one row per run and an
//! aggregate.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, bail};
use clap::Args;
use cli_args::ScenarioOverrides;
use serde_json::{Map, Value, json};
use sim::batch::RunStatus;

#[derive(Args)]
#[command(
    about = "Run a scenario over many seeds, or a directory of scenarios (a suite), in parallel",
    long_about = "Runs CONFIG (with every --set) once per seed of --seeds, in-process as `swarm sim` \
does, --jobs runs at a time. CONFIG may also be a directory (a suite, e.g. from `swarm generate`): \
then every *.toml in it runs once with its own seed (and every --set), and --out gets \
suite_summary.json (counts and one row per scenario), suite.html (one sortable row per scenario, \
failures first, each linking to its run's report.html) and runs/<name>/ for every run (of a \
sound run only its report.html, summary.json, config.toml, meta.json and events.csv unless \
--keep-runs). \
For seeds, writes to --out:\n  \
batch.csv           one row per run as it finishes: seed, status (sound, unsound, diverged, \
stopped, error), failures (;-separated), then every numeric figure of summary.json (alphabetical)\n  \
batch_summary.json  seeds, runs (started), sound, unsound, diverged, stopped, errors, not_started \
(each with its seeds), failures by kind, and min / \
median / max of every figure over the runs that have it\n  \
runs/seed-<N>/      the run directory (no plots) of every run that was not sound; --keep-runs \
keeps every one\n\
Prints the aggregate at the end; shows a progress bar on a terminal. Ctrl-C stops the runs in \
flight (their rows say stopped), starts no more, and writes what is done.\n\n\
Exit status: 0 every run sound, 5 any run unsound (rigidity lost, a collision, a diverged \
estimate), diverged or stopped, 2 bad input (flags, config, --seeds), 1 files not written."
)]
pub struct BatchArgs {
    /// Scenario TOML file, or a directory of them (a suite).
    config: PathBuf,
    /// Seeds: an inclusive range `A..B` or a list `1,4,9` [default: 1..10]; not with a
    /// suite, whose scenarios carry their own.
    #[arg(long, value_name = "A..B|LIST")]
    seeds: Option<String>,
    /// Runs at a time (default: the machine's cores).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    #[command(flatten)]
    scenario: ScenarioOverrides,
    #[command(flatten)]
    output: crate::sim_cmd::OutputArgs,
    /// Keep the run directory of every run, not only of those that were not sound.
    #[arg(long)]
    keep_runs: bool,
}

/// Parses `A..B` (inclusive) or `a,b,c`.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let bad = || format!("--seeds {text:?}: expected A..B (inclusive, A <= B) or a list 1,4,9");
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let (a, b): (u64, u64) = (
            a.trim().parse().with_context(bad)?,
            b.trim().parse().with_context(bad)?,
        );
        if a > b {
            bail!(bad());
        }
        (a..=b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse().with_context(bad))
            .collect::<Result<_>>()?
    };
    if seeds.is_empty() {
        bail!(bad());
    }
    const MAX_RUNS: usize = 100_000;
    if seeds.len() > MAX_RUNS {
        bail!("--seeds {text:?}: {} runs, at most {MAX_RUNS}", seeds.len());
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if sorted.windows(2).any(|w| w[0] == w[1]) {
        bail!("--seeds {text:?}: a seed is listed twice");
    }
    Ok(seeds)
}

/// One finished run as a row.
struct Row {
    seed: u64,
    status: RunStatus,
    failures: Vec<rundir::Failure>,
    /// Numeric figures of its summary (none for an error).
    figures: Map<String, Value>,
    error: Option<String>,
}

const BATCH_CSV: &str = "batch.csv";
const BATCH_SUMMARY: &str = "batch_summary.json";

pub fn run(args: &BatchArgs) -> Result<u8> {
    if args.scenario.seed.is_some() {
        bail!("--seed: swarm batch takes its seeds from --seeds");
    }
    if args.config.is_dir() {
        if args.seeds.is_some() {
            bail!("--seeds: a suite's scenarios carry their own seeds");
        }
        return crate::suite::run(&crate::suite::SuiteArgs {
            dir: &args.config,
            overrides: args.scenario.assignments(),
            jobs: args.jobs,
            out: args.output.out.clone(),
            force: args.output.force,
            keep_runs: args.keep_runs,
        });
    }
    let seeds_text = args.seeds.as_deref().unwrap_or("1..10");
    let seeds = parse_seeds(seeds_text)?;
    let overrides = args.scenario.assignments();
    // Every seed's scenario is validated before any run starts: bad input fails at once.
    let (scenario, _) = sim::load_checked(&args.config, &overrides)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        bail!("--jobs 0: at least one run at a time");
    }
    let out = match &args.output.out {
        Some(dir) => dir.clone(),
        None => rundir::default_run_dir(&format!("{}-batch", scenario.name), None),
    };
    claim_batch_dir(&out, args.output.force)?;
    let stop = cli_args::stop_flag()?;
    eprintln!(
        "swarm batch: {} over {} seeds ({}), {} at a time, directory {}",
        scenario.name,
        seeds.len(),
        seeds_text,
        jobs.min(seeds.len()),
        out.display()
    );

    let header_keys = figure_keys(&scenario);
    let mut header = vec![
        "seed".to_owned(),
        "status".to_owned(),
        "failures".to_owned(),
    ];
    header.extend(header_keys.iter().cloned());
    header.push("error".to_owned());
    let writer = create_csv(&out.join(BATCH_CSV), &header)?;

    let rows = run_parallel(
        seeds.len(),
        jobs,
        "runs",
        &stop,
        |k| run_one(args, &overrides, &out, seeds[k], &stop),
        |row| write_row(&writer, &header_keys, row),
        |row| (row.status == RunStatus::Sound, describe(row)),
    )?;
    let mut rows: Vec<Row> = rows.into_iter().flatten().collect();
    rows.sort_by_key(|r| r.seed);
    let summary = aggregate(&scenario.name, &seeds, &rows, &header_keys);
    let path = out.join(BATCH_SUMMARY);
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("write {}", path.display()))?;
    print_aggregate(&summary, &header_keys)?;
    outln!("batch directory: {}", out.display())?;
    let all_sound = rows.len() == seeds.len() && rows.iter().all(|r| r.status == RunStatus::Sound);
    Ok(if all_sound {
        0
    } else if rows.iter().any(|r| r.status == RunStatus::Error) {
        crate::EXIT_RUN_FAILED
    } else {
        rundir::EXIT_RUN_UNSOUND
    })
}

/// A CSV file with its header on disk at once, for rows written from several threads.
pub(crate) fn create_csv(
    path: &Path,
    header: &[impl AsRef<[u8]>],
) -> Result<Mutex<csv::Writer<std::fs::File>>> {
    let mut writer =
        csv::Writer::from_path(path).with_context(|| format!("create {}", path.display()))?;
    writer.write_record(header)?;
    writer.flush()?;
    Ok(Mutex::new(writer))
}

/// [`sim::batch::run_parallel`] with each row's line (`describe`: whether it is sound, and
/// the line) on stderr — above a progress bar on a terminal, where only the rows that are
/// not sound are printed; `record` writes each finished row at once.
pub(crate) fn run_parallel<R: Send>(
    count: usize,
    jobs: usize,
    what: &str,
    stop: &AtomicBool,
    run: impl Fn(usize) -> R + Sync,
    record: impl Fn(&R) -> Result<()> + Sync,
    describe: impl Fn(&R) -> (bool, String) + Sync,
) -> Result<Vec<Option<R>>> {
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(count as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, ~{{eta}} left {{msg}}"
            ))
            .expect("template"),
        );
        bar
    });
    let rows = sim::batch::run_parallel(count, jobs, stop, run, |row| {
        let written = record(row);
        let (sound, line) = describe(row);
        match &progress {
            Some(bar) => {
                if !sound {
                    bar.println(line);
                }
                bar.inc(1);
            }
            None => eprintln!("{line}"),
        }
        written
    });
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    rows
}

/// Refuses a non-empty directory unless `force` and it holds an earlier batch.
pub(crate) fn claim_batch_dir(dir: &Path, force: bool) -> Result<()> {
    let occupied = std::fs::read_dir(dir).is_ok_and(|mut e| e.next().is_some());
    if occupied {
        if !force {
            bail!(
                "{}: exists and is not empty; choose another --out, or pass --force to replace the earlier batch in it",
                dir.display()
            );
        }
        if !dir.join(BATCH_CSV).is_file() && !dir.join(crate::suite::SUITE_CSV).is_file() {
            bail!(
                "{}: is not a batch directory (no {BATCH_CSV}); --force only replaces an earlier batch",
                dir.display()
            );
        }
        std::fs::remove_dir_all(dir).with_context(|| format!("remove {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir.join("runs")).with_context(|| format!("create {}", dir.display()))
}

/// The numeric figures of a summary, as `batch.csv`'s columns (alphabetical).
fn figure_keys(scenario: &scenario::Scenario) -> Vec<String> {
    let probe = rundir::Summary::assemble(
        scenario,
        rundir::RunEnd::Unknown,
        String::new(),
        false,
        rundir::metrics::Accumulator::new(1.0, 1.0, 1.0).finish(),
        rundir::RunCounts::from_events(&[], f64::NAN, (0, 0)),
        0.0,
        0.0,
        None,
    );
    numeric_figures(&probe).keys().cloned().collect()
}

pub(crate) fn numeric_figures(summary: &rundir::Summary) -> Map<String, Value> {
    let Ok(Value::Object(map)) = serde_json::to_value(summary) else {
        return Map::new();
    };
    // NaN figures serialize as null: keep the key, so every row has the same columns.
    map.into_iter()
        .filter(|(k, v)| k != "seed" && (v.is_number() || v.is_null() || v.is_boolean()))
        .map(|(k, v)| match v {
            Value::Bool(b) => (k, json!(u8::from(b))),
            other => (k, other),
        })
        .collect()
}

fn run_one(
    args: &BatchArgs,
    overrides: &[String],
    out: &Path,
    seed: u64,
    stop: &Arc<AtomicBool>,
) -> Row {
    let mut with_seed = overrides.to_vec();
    with_seed.push(format!("seed={seed}"));
    let error_row = |e: String| Row {
        seed,
        status: RunStatus::Error,
        failures: Vec::new(),
        figures: Map::new(),
        error: Some(e),
    };
    let scenario = match sim::load_checked(&args.config, &with_seed) {
        Ok((s, _)) => s,
        Err(e) => return error_row(e.to_string()),
    };
    let dir = out.join("runs").join(format!("seed-{seed}"));
    let (status, summary) = match sim::batch::run_one(&scenario, &dir, stop) {
        Ok(ended) => ended,
        Err(e) => return error_row(e),
    };
    if status == RunStatus::Sound && !args.keep_runs {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Row {
        seed,
        status,
        failures: summary.failures.clone(),
        figures: numeric_figures(&summary),
        error: None,
    }
}

fn write_row(writer: &Mutex<csv::Writer<std::fs::File>>, keys: &[String], row: &Row) -> Result<()> {
    let mut record = vec![
        row.seed.to_string(),
        row.status.to_string(),
        rundir::join_failures(&row.failures, ";"),
    ];
    record.extend(keys.iter().map(|k| match row.figures.get(k) {
        Some(Value::Number(n)) => n.to_string(),
        _ => String::new(),
    }));
    record.push(row.error.clone().unwrap_or_default());
    let mut writer = writer.lock().unwrap();
    writer.write_record(&record)?;
    // A row per finished run reaches the disk at once: Ctrl-C or a kill loses none.
    writer.flush()?;
    Ok(())
}

fn describe(row: &Row) -> String {
    let figure = |k: &str| {
        row.figures
            .get(k)
            .and_then(Value::as_f64)
            .unwrap_or(f64::NAN)
    };
    match row.status {
        RunStatus::Error => format!(
            "seed {}: error: {}",
            row.seed,
            row.error.as_deref().unwrap_or("")
        ),
        status => format!(
            "seed {}: {status}{} (lambda7 min {:.3}, e_lambda rel mean {:.2}%, collisions {})",
            row.seed,
            if row.failures.is_empty() {
                String::new()
            } else {
                format!(" [{}]", rundir::join_failures(&row.failures, ", "))
            },
            figure("lambda7_min"),
            100.0 * figure("e_lambda_rel_mean"),
            figure("collisions"),
        ),
    }
}

/// Counts and min / median / max of every figure.
fn aggregate(scenario: &str, seeds: &[u64], rows: &[Row], keys: &[String]) -> Value {
    let count = |status: RunStatus| rows.iter().filter(|r| r.status == status).count();
    let seeds_of = |status: RunStatus| {
        rows.iter()
            .filter(|r| r.status == status)
            .map(|r| r.seed)
            .collect::<Vec<_>>()
    };
    let mut by_kind = Map::new();
    for r in rows {
        for f in &r.failures {
            let n = by_kind.get(f.as_str()).and_then(Value::as_u64).unwrap_or(0);
            by_kind.insert(f.as_str().to_owned(), json!(n + 1));
        }
    }
    let mut figures = Map::new();
    for key in keys {
        let mut values: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.figures.get(key).and_then(Value::as_f64))
            .filter(|v| v.is_finite())
            .collect();
        if values.is_empty() {
            continue;
        }
        values.sort_by(f64::total_cmp);
        let median = rundir::percentile(&values, 0.5);
        figures.insert(
            key.clone(),
            json!({"min": values[0], "median": median, "max": values[values.len() - 1], "runs": values.len()}),
        );
    }
    json!({
        "scenario": scenario,
        "seeds": seeds.len(),
        "runs": rows.len(),
        "sound": count(RunStatus::Sound),
        "unsound": count(RunStatus::Unsound),
        "diverged": count(RunStatus::Diverged),
        "stopped": count(RunStatus::Stopped),
        "errors": count(RunStatus::Error),
        "not_started": seeds.len() - rows.len(),
        "failures_by_kind": by_kind,
        "unsound_seeds": seeds_of(RunStatus::Unsound),
        "diverged_seeds": seeds_of(RunStatus::Diverged),
        "stopped_seeds": seeds_of(RunStatus::Stopped),
        "error_seeds": seeds_of(RunStatus::Error),
        "not_started_seeds": seeds
            .iter()
            .filter(|s| !rows.iter().any(|r| r.seed == **s))
            .collect::<Vec<_>>(),
        "figures": figures,
    })
}

fn print_aggregate(summary: &Value, keys: &[String]) -> Result<()> {
    outln!(
        "{}: {} of {} runs sound; unsound {}, diverged {}, stopped {}, errors {}, not started {}; failures {}",
        summary["scenario"].as_str().unwrap_or(""),
        summary["sound"],
        summary["seeds"],
        summary["unsound"],
        summary["diverged"],
        summary["stopped"],
        summary["errors"],
        summary["not_started"],
        summary["failures_by_kind"]
    )?;
    outln!(
        "{:<32} {:>14} {:>14} {:>14}",
        "figure",
        "min",
        "median",
        "max"
    )?;
    for key in keys {
        if let Some(f) = summary["figures"].get(key) {
            let g = |k: &str| f[k].as_f64().unwrap_or(f64::NAN);
            outln!(
                "{key:<32} {:>14.6} {:>14.6} {:>14.6}",
                g("min"),
                g("median"),
                g("max")
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_seeds;

    #[test]
    fn seeds_parse_as_ranges_and_lists_and_bad_ones_are_refused() {
        assert_eq!(parse_seeds("1..4").unwrap(), [1, 2, 3, 4]);
        assert_eq!(parse_seeds("7..7").unwrap(), [7]);
        assert_eq!(parse_seeds("3, 1,9").unwrap(), [3, 1, 9]);
        for bad in [
            "",
            "4..1",
            "a..3",
            "1..",
            "1,,2",
            "1,1",
            "-1..3",
            "0..200000",
        ] {
            assert!(parse_seeds(bad).is_err(), "{bad:?} accepted");
        }
    }
}
