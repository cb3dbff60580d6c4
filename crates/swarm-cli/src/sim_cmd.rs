//! `swarm check` and `swarm sim`: scenario validation and the in-process closed loop.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;

use cli_args::{OVERRIDE_HELP, ScenarioOverrides};

#[derive(Args)]
#[command(
    about = "Validate a scenario config and print the start's rigidity figures",
    long_about = "Validates a scenario TOML exactly as `swarm sim` does: unknown keys, NaN or infinite \
numbers, negative or inconsistent values, a start that is not infinitesimally rigid with lambda7 > \
potential.lambda_min (Assumption III.4), a special agent without two non-collinear neighbours, and \
estimator gains that break the convergence conditions (k1 > k2*lambda7 and k3 > k2*lambda7 for the \
projected estimator, k1*mu_min(T'T) > k2*lambda7 for the paper's) or an unstable explicit step. \
Prints the start's lambda7, lambda8 and edge count. Exit status 2 with one line naming the key \
and value when the config is refused."
)]
pub struct CheckArgs {
    /// Scenario TOML file.
    config: PathBuf,
    #[arg(long = "set", value_name = "KEY=VALUE", help = OVERRIDE_HELP)]
    overrides: Vec<String>,
}

#[derive(Args)]
#[command(
    about = "Run a scenario in one process (world and every agent in lockstep), as fast as the machine allows",
    long_about = "Runs the closed loop of the paper in one process: the world (quadrotor dynamics, sensing) \
and every agent's pipeline (position estimator, PI consensus, eigenvector estimator, controller) in \
lockstep. Writes the run directory: config.toml (resolved), rigidity.csv (t_s, true lambda7, lambda8, \
gap, edge count, e_lambda, e_lambda_rel, every agent's lambda7_hat), summary.json, the figures and \
report.html (everything on one page). Shows a progress \
bar on a terminal. Ctrl-C ends the run early with every file written (summary.json has \
\"completed\": false)."
)]
pub struct SimArgs {
    /// Scenario TOML file.
    config: PathBuf,
    #[command(flatten)]
    scenario: ScenarioOverrides,
    #[command(flatten)]
    output: OutputArgs,
    #[command(flatten)]
    live: cli_args::LiveArgs,
    /// With --live: simulated seconds per wall-clock second (1 = real time, so that the
    /// view can be followed; 0 = as fast as the machine allows). The numbers do not depend
    /// on it.
    #[arg(long, value_name = "X", default_value_t = 1.0, requires = "live")]
    live_speed: f64,
    #[command(flatten)]
    ros2: cli_args::Ros2Args,
}

/// Where a command writes: `swarm sim`'s run directory, `swarm batch`'s batch directory.
#[derive(Args, Debug)]
pub struct OutputArgs {
    /// Directory to write; default runs/<scenario>-<UTC timestamp>/ for a run,
    /// runs/<scenario>-batch-<UTC timestamp>/ for a batch.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace an earlier run (batch) in an existing non-empty --out (refused without it,
    /// and refused for a directory that is not a run (batch) directory).
    #[arg(long)]
    pub force: bool,
}

pub fn check(args: &CheckArgs) -> Result<()> {
    let (scenario, report) = sim::load_checked(&args.config, &args.overrides)?;
    outln!("{}: ok", args.config.display())?;
    for (label, text) in sim::check::check_lines(&scenario, &report) {
        outln!("{label:<14} {text}")?;
    }
    Ok(())
}

pub fn run(args: &SimArgs) -> Result<u8> {
    let (scenario, report) = sim::load_checked(&args.config, &args.scenario.assignments())?;
    let out = match &args.output.out {
        Some(dir) => dir.clone(),
        None => rundir::default_run_dir(&scenario.name, None),
    };
    rundir::claim_run_dir(&out, args.output.force)?;
    let stop = cli_args::stop_flag()?;
    eprintln!(
        "swarm sim: {} ({} agents, {} estimator, {} s, seed {}), start lambda7 {:.3}, run directory {}",
        scenario.name,
        scenario.n(),
        scenario.estimator.mode.as_str(),
        scenario.duration,
        scenario.seed,
        report.lambda7,
        out.display()
    );
    for warning in scenario.warnings() {
        eprintln!("swarm sim: warning: {warning}");
    }
    if !(args.live_speed.is_finite() && args.live_speed >= 0.0) {
        return Err(cli_args::BadInput(format!(
            "--live-speed {}: must be a finite number >= 0 (1 = real time, 0 = as fast as possible)",
            args.live_speed
        ))
        .into());
    }
    let live = live::serve(args.live.address(), &scenario.name, "swarm sim")?;
    let pace = (live.is_some() && args.live_speed > 0.0).then_some(args.live_speed);
    // In one process the clock is simulated: stamps and /clock follow it.
    let ros2 = ros2::serve(&args.ros2, scenario.n(), &[], true, "swarm sim")?;
    let live = rundir::combine_sinks([live, ros2.map(|p| p as Arc<dyn rundir::LiveSink>)]);
    let summary = sim::run(
        &scenario,
        &sim::RunOptions {
            out_dir: &out,
            progress: std::io::stderr().is_terminal(),
            stop: &stop,
            pace,
            live,
        },
    )?;
    // A diverged run already returned its error above, with its files written.
    if let Err(e) = report::report(&out) {
        eprintln!("swarm sim: plots not written: {e}");
    }
    print_summary(&summary)?;
    outln!("run directory: {}", out.display())?;
    let page = out.join(report::REPORT_HTML);
    if page.is_file() {
        outln!("report page: {}", page.display())?;
    }
    Ok(unsound_status("swarm sim", &summary))
}

/// 0 for a sound run; for one whose summary records failures, one loud line on stderr and
/// [`rundir::EXIT_RUN_UNSOUND`].
pub fn unsound_status(command: &str, summary: &rundir::Summary) -> u8 {
    match summary.failure_line() {
        Some(line) => {
            eprintln!("{command}: FAILED: {line}");
            rundir::EXIT_RUN_UNSOUND
        }
        None => 0,
    }
}

/// The short human summary printed at the end of a run and by `swarm report`.
pub fn print_summary(summary: &rundir::Summary) -> Result<()> {
    if summary.wall_s.is_finite() {
        outln!(
            "{}: {} s simulated in {:.2} s ({:.0}x real time)",
            summary.exit_reason,
            summary.duration_s,
            summary.wall_s,
            summary.realtime_factor
        )?;
    } else {
        outln!(
            "{}: {} s simulated (wall time not recorded)",
            summary.exit_reason,
            summary.duration_s
        )?;
    }
    outln!(
        "lambda7 min {:.3} (lambda_min {}), below min {:.1}% | gap min {:.3}",
        summary.lambda7_min,
        summary.lambda_min,
        100.0 * summary.lambda7_below_min_fraction,
        summary.lambda_gap_min
    )?;
    outln!(
        "e_lambda rel mean {:.2}% p95 {:.2}% | position error mean {:.3} m max {:.3} m | tracking mean {:.4} m max {:.4} m",
        100.0 * summary.e_lambda_rel_mean,
        100.0 * summary.e_lambda_rel_p95,
        summary.position_error_mean,
        summary.position_error_max,
        summary.tracking_error_mean,
        summary.tracking_error_max
    )?;
    outln!(
        "edges {}..{}, {} lost ({} range, {} occlusion), {} gained | min pair distance {:.3} m | collisions {}",
        summary.edges_min,
        summary.edges_max,
        summary.edge_losses,
        summary.edge_losses_range,
        summary.edge_losses_occlusion,
        summary.edge_gains,
        summary.min_pair_distance,
        summary.collisions
    )?;
    outln!(
        "oscillation median {:.3} max {:.3} | centroid displacement {:.2} m (follow ratio {:.2}, team {:.3} m/s against the operated robots' {:.3}) | e_lambda8 rel mean {:.2}%",
        summary.oscillation_median,
        summary.oscillation_max,
        summary.centroid_displacement,
        summary.follow_ratio,
        summary.team_speed,
        summary.operated_speed,
        100.0 * summary.e_lambda8_rel_mean
    )?;
    Ok(())
}

#[derive(Args)]
#[command(
    about = "Rebuild a run directory's plots and summary from its CSVs",
    long_about = "Reads a run directory (config.toml, rigidity.csv, truth.csv, agents.csv, weights.csv, \
events.csv), redraws the figures (fig7_position_error, fig8_lambda7, fig9_weights, fig10_edges, \
fig11_positions, fig12_tracking_error, trajectories_top, lambda_gap; PNG and SVG) and report.html \
(one self-contained page: verdict, summary, figures, events, scenario, meta), recomputes the \
summary from the CSVs and prints it. The recomputed summary is written to summary.json when the run \
left none (a crash), else to summary_recomputed.json next to the live one. A missing, empty or \
truncated file is refused with its name (exit status 2)."
)]
pub struct ReportArgs {
    /// The run directory.
    run_dir: PathBuf,
}

pub fn report(args: &ReportArgs) -> Result<u8> {
    report_dir(&args.run_dir)
}

/// `swarm report DIR` (also what `swarm launch` does for a run whose world-sim died).
pub fn report_dir(run_dir: &std::path::Path) -> Result<u8> {
    let summary = report::report(run_dir)?;
    let live = run_dir.join(rundir::schema::SUMMARY_JSON);
    let path = if live.is_file() {
        run_dir.join("summary_recomputed.json")
    } else {
        live
    };
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("write {}", path.display()))?;
    print_summary(&summary)?;
    outln!(
        "plots: {} (.png, .svg); page: {}; summary: {}",
        report::FIGURES.join(", "),
        run_dir.join(report::REPORT_HTML).display(),
        path.display()
    )?;
    Ok(unsound_status("swarm report", &summary))
}
