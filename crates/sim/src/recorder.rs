//! The run directory: resolved config, CSV time series, events, `meta.json` and
//! `summary.json`. Used by the in-process driver and by world-sim alike.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use agent_pipeline::AgentState;
use rigidity::Vec3;
use rigidity::weights::{PairWeight, pair_weights, weighted_framework};
use scenario::Scenario;
use serde::Serialize;
use world::World;

use crate::summary::{MessageStats, max, mean, percentile};
use crate::{ExitReason, SimError, Summary};

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_owned(),
        source,
    }
}

/// One CSV file of the run directory.
struct Table {
    path: PathBuf,
    writer: csv::Writer<BufWriter<File>>,
}

impl Table {
    fn create(dir: &Path, name: &str, header: &[String]) -> Result<Self, SimError> {
        let path = dir.join(name);
        let file = File::create(&path).map_err(io(&path))?;
        let mut table = Self {
            writer: csv::Writer::from_writer(BufWriter::new(file)),
            path,
        };
        table.row(header.iter().cloned())?;
        Ok(table)
    }

    fn row(&mut self, fields: impl IntoIterator<Item = String>) -> Result<(), SimError> {
        let record: Vec<String> = fields.into_iter().collect();
        self.writer
            .write_record(&record)
            .map_err(|source| SimError::Csv {
                path: self.path.clone(),
                source,
            })
    }

    fn flush(&mut self) -> Result<(), SimError> {
        self.writer.flush().map_err(io(&self.path))
    }
}

/// `meta.json`: what produced the run directory.
#[derive(Debug, Clone, Serialize)]
pub struct Meta {
    pub version: &'static str,
    pub git_commit: Option<&'static str>,
    pub scenario: String,
    pub seed: u64,
    /// `in-process`, `lockstep` or `realtime`.
    pub mode: String,
    pub run_id: Option<String>,
    pub host: String,
    pub start_utc: String,
    pub end_utc: Option<String>,
    pub exit_reason: Option<String>,
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown".to_owned())
}

fn header(fixed: &[&str], per: impl Iterator<Item = String>) -> Vec<String> {
    fixed.iter().map(|s| s.to_string()).chain(per).collect()
}

fn num(x: f64) -> String {
    x.to_string()
}

/// Samples the truth against the agents' estimates at the log rate, accumulates the
/// summary, and writes the run directory.
pub struct Recorder {
    scenario: Scenario,
    dir: PathBuf,
    meta: Meta,
    rigidity: Table,
    truth: Table,
    agents: Table,
    weights: Table,
    rows_since_flush: usize,
    lambda7: Vec<f64>,
    gap: Vec<f64>,
    e_lambda: Vec<f64>,
    e_lambda_rel: Vec<f64>,
    position_error: Vec<f64>,
    position_error_max: f64,
    tracking_error: Vec<f64>,
    tracking_error_max: f64,
    edges_min: u64,
    edges_max: u64,
    events: Vec<(f64, String, String)>,
    /// Agents whose process is alive (all, in one-process runs).
    live: Vec<bool>,
}

impl Recorder {
    /// Creates the run directory's files. `mode`: `in-process`, `lockstep` or `realtime`.
    pub fn create(
        scenario: &Scenario,
        dir: &Path,
        mode: &str,
        run_id: Option<&str>,
    ) -> Result<Self, SimError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let config_path = dir.join("config.toml");
        std::fs::write(&config_path, scenario.to_toml()).map_err(io(&config_path))?;
        let n = scenario.n();
        let rigidity = Table::create(
            dir,
            "rigidity.csv",
            &header(
                &[
                    "t_s",
                    "lambda7",
                    "lambda8",
                    "lambda_gap",
                    "edges",
                    "e_lambda",
                    "e_lambda_rel",
                ],
                (0..n).map(|i| format!("lambda7_hat_{i}")),
            ),
        )?;
        let truth = Table::create(
            dir,
            "truth.csv",
            &header(
                &["t_s"],
                (0..n).flat_map(|i| {
                    [
                        "ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "vx_mps", "vy_mps",
                        "vz_mps",
                    ]
                    .map(|q| format!("robot{i}_{q}"))
                }),
            ),
        )?;
        let agents = Table::create(
            dir,
            "agents.csv",
            &header(
                &["t_s"],
                (0..n).flat_map(|i| {
                    [
                        "px_hat_m",
                        "py_hat_m",
                        "pz_hat_m",
                        "vx_hat",
                        "vy_hat",
                        "vz_hat",
                        "lambda7_hat",
                        "cmd_x_mps",
                        "cmd_y_mps",
                        "cmd_z_mps",
                    ]
                    .map(|q| format!("agent{i}_{q}"))
                }),
            ),
        )?;
        let weights = Table::create(
            dir,
            "weights.csv",
            &header(
                &["t_s"],
                rigidity::complete_graph(n).into_iter().flat_map(|[u, v]| {
                    ["w", "alpha", "beta", "gamma_range", "gamma_los"]
                        .map(|q| format!("{q}_{u}_{v}"))
                }),
            ),
        )?;
        let meta = Meta {
            version: env!("CARGO_PKG_VERSION"),
            git_commit: option_env!("RIGIDSWARM_GIT_COMMIT"),
            scenario: scenario.name.clone(),
            seed: scenario.seed,
            mode: mode.to_owned(),
            run_id: run_id.map(str::to_owned),
            host: host_name(),
            start_utc: crate::utc_iso(),
            end_utc: None,
            exit_reason: None,
        };
        let recorder = Self {
            scenario: scenario.clone(),
            dir: dir.to_owned(),
            meta,
            rigidity,
            truth,
            agents,
            weights,
            rows_since_flush: 0,
            lambda7: Vec::new(),
            gap: Vec::new(),
            e_lambda: Vec::new(),
            e_lambda_rel: Vec::new(),
            position_error: Vec::new(),
            position_error_max: f64::NAN,
            tracking_error: Vec::new(),
            tracking_error_max: f64::NAN,
            edges_min: u64::MAX,
            edges_max: 0,
            events: Vec::new(),
            live: vec![true; n],
        };
        recorder.write_meta()?;
        Ok(recorder)
    }

    fn write_meta(&self) -> Result<(), SimError> {
        let path = self.dir.join("meta.json");
        let text = serde_json::to_string_pretty(&self.meta).expect("meta serializes");
        std::fs::write(&path, text + "\n").map_err(io(&path))
    }

    /// Marks an agent whose process died: from now on the truth figures are those of
    /// the live team (its robot is still in `truth.csv` and still counts in α).
    pub fn agent_died(&mut self, agent: usize) {
        if let Some(alive) = self.live.get_mut(agent) {
            *alive = false;
        }
    }

    /// One logged instant: the truth now against the estimates the agents broadcast last
    /// (`states` in any order, at most one per agent id) and their commands.
    pub fn log(
        &mut self,
        world: &World,
        states: &[AgentState],
        commands: &[Vec3],
    ) -> Result<(), SimError> {
        let time = world.time();
        let t = format!("{time:.6}");
        let positions = world.positions();
        let n = positions.len();
        let state = |i: usize| states.iter().find(|s| s.id == i);
        let pairs = pair_weights(&self.scenario.weights, &positions, world.obstacles());

        // The live team's framework (everyone, unless an agent process died).
        let live: Vec<usize> = (0..n).filter(|&i| self.live[i]).collect();
        let index = |i: usize| live.iter().position(|&j| j == i);
        let live_pairs: Vec<PairWeight> = pairs
            .iter()
            .filter_map(|p| {
                let (u, v) = (index(p.u)?, index(p.v)?);
                Some(PairWeight { u, v, ..p.clone() })
            })
            .collect();
        let live_positions: Vec<Vec3> = live.iter().map(|&i| positions[i]).collect();
        let diverged = || SimError::Diverged {
            time,
            dir: self.dir.clone(),
        };
        let spectrum = weighted_framework(live_positions, &live_pairs)
            .map_err(|_| diverged())?
            .spectrum();
        let lambda7 = spectrum.lambda7();
        let lambda8 = spectrum.lambda8().ok_or_else(diverged)?;
        let edges = live_pairs.iter().filter(|p| p.weight > 0.0).count();
        let e_lambda = mean(
            &live
                .iter()
                .filter_map(|&i| state(i))
                .map(|s| (lambda7 - s.lambda7_hat).abs())
                .collect::<Vec<_>>(),
        );
        let e_lambda_rel = e_lambda / lambda7;

        // Relative to the special agent (the common origin), or the first live agent once
        // the special one is gone.
        let special = self.scenario.agents.special;
        let origin = if self.live[special] { special } else { live[0] };
        let errors: Vec<f64> = live
            .iter()
            .filter(|&&i| i != origin)
            .filter_map(|&i| {
                let estimated = state(i)?.position - state(origin)?.position;
                Some((estimated - (positions[i] - positions[origin])).norm())
            })
            .collect();
        let tracking = mean(
            &world
                .references()
                .iter()
                .zip(&positions)
                .map(|(r, p)| (r - p).norm())
                .collect::<Vec<_>>(),
        );

        self.lambda7.push(lambda7);
        self.gap.push(lambda8 - lambda7);
        self.tracking_error.push(tracking);
        self.tracking_error_max = self.tracking_error_max.max(tracking);
        if time >= self.scenario.controller.warmup {
            self.e_lambda.push(e_lambda);
            self.e_lambda_rel.push(e_lambda_rel);
            self.position_error.push(mean(&errors));
            self.position_error_max = self.position_error_max.max(max(&errors));
        }

        let hat = |i: usize| match state(i) {
            Some(s) if self.live[i] => num(s.lambda7_hat),
            _ => String::new(),
        };
        let rigidity_row = [
            t.clone(),
            num(lambda7),
            num(lambda8),
            num(lambda8 - lambda7),
            edges.to_string(),
            num(e_lambda),
            num(e_lambda_rel),
        ]
        .into_iter()
        .chain((0..n).map(hat))
        .collect::<Vec<_>>();
        self.rigidity.row(rigidity_row)?;

        let mut truth = vec![t.clone()];
        for ((r, p), v) in world
            .references()
            .iter()
            .zip(&positions)
            .zip(world.velocities())
        {
            truth.extend([r.x, r.y, r.z, p.x, p.y, p.z, v.x, v.y, v.z].map(num));
        }
        self.truth.row(truth)?;

        let mut agents = vec![t.clone()];
        for i in 0..n {
            match state(i) {
                Some(s) if self.live[i] => {
                    let c = commands.get(i).copied().unwrap_or_default();
                    let (p, v) = (s.position, s.eigenvector);
                    agents.extend(
                        [p.x, p.y, p.z, v.x, v.y, v.z, s.lambda7_hat, c.x, c.y, c.z].map(num),
                    );
                }
                _ => agents.extend(std::iter::repeat_n(String::new(), 10)),
            }
        }
        self.agents.row(agents)?;

        let mut weights = vec![t];
        for p in &pairs {
            let f = p.factors;
            weights.extend([p.weight, f.alpha, f.beta, f.gamma_range, f.gamma_los].map(num));
        }
        self.weights.row(weights)?;

        // Flush about once a second, so little is lost if the process is killed.
        self.rows_since_flush += 1;
        if self.rows_since_flush as f64 >= self.scenario.rates.log_hz {
            self.rows_since_flush = 0;
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), SimError> {
        self.rigidity.flush()?;
        self.truth.flush()?;
        self.agents.flush()?;
        self.weights.flush()
    }

    /// Per-tick figures that are cheap: the sensed edge count.
    pub fn after_tick(&mut self, world: &World) {
        let edges = world.sensed().iter().filter(|&&s| s).count() as u64;
        self.edges_min = self.edges_min.min(edges);
        self.edges_max = self.edges_max.max(edges);
    }

    /// Records an event the world does not know of, e.g. an agent process that died.
    pub fn event(&mut self, time: f64, event: &str, detail: String) {
        self.events.push((time, event.to_owned(), detail));
    }

    /// Flushes every file and writes `events.csv`, `summary.json` and the final
    /// `meta.json`; `messages` adds the multi-process runtime's message figures.
    pub fn finish(
        mut self,
        world: &World,
        wall_s: f64,
        exit: &ExitReason,
        messages: Option<MessageStats>,
    ) -> Result<Summary, SimError> {
        self.flush()?;
        let lambda_min = self.scenario.potential.lambda_min;
        let below = self.lambda7.iter().filter(|&&l| l <= lambda_min).count();
        let duration_s = world.time();
        let summary = Summary {
            scenario: self.scenario.name.clone(),
            seed: self.scenario.seed,
            estimator: self.scenario.estimator.mode.as_str().to_owned(),
            completed: *exit == ExitReason::Completed,
            exit_reason: exit.describe(),
            lambda_min,
            lambda7_min: self.lambda7.iter().copied().fold(f64::INFINITY, f64::min),
            lambda7_below_min_fraction: below as f64 / self.lambda7.len().max(1) as f64,
            lambda_gap_min: self.gap.iter().copied().fold(f64::INFINITY, f64::min),
            e_lambda_mean: mean(&self.e_lambda),
            e_lambda_p95: percentile(&self.e_lambda, 0.95),
            e_lambda_rel_mean: mean(&self.e_lambda_rel),
            e_lambda_rel_p95: percentile(&self.e_lambda_rel, 0.95),
            position_error_mean: mean(&self.position_error),
            position_error_max: self.position_error_max,
            tracking_error_mean: mean(&self.tracking_error),
            tracking_error_max: self.tracking_error_max,
            min_pair_distance: world.min_pair_distance(),
            collisions: world.collisions().len() as u64,
            edges_min: self.edges_min,
            edges_max: self.edges_max,
            edge_losses: world.edge_losses(),
            edge_gains: world.edge_gains(),
            duration_s,
            wall_s,
            realtime_factor: duration_s / wall_s.max(1e-9),
            messages,
        };

        let mut rows: Vec<(f64, String, String)> = world
            .collisions()
            .iter()
            .map(|c| (c.time, "collision".to_owned(), c.what.clone()))
            .collect();
        rows.extend(
            world
                .events()
                .iter()
                .map(|e| (e.time, e.kind.to_owned(), e.detail.clone())),
        );
        rows.append(&mut self.events);
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut events = Table::create(
            &self.dir,
            "events.csv",
            &header(&["t_s", "event", "detail"], std::iter::empty()),
        )?;
        for (time, event, detail) in rows {
            events.row([format!("{time:.6}"), event, detail])?;
        }
        events.flush()?;

        let path = self.dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary).expect("summary serializes");
        std::fs::write(&path, text + "\n").map_err(io(&path))?;
        self.meta.end_utc = Some(crate::utc_iso());
        self.meta.exit_reason = Some(exit.describe());
        self.write_meta()?;
        Ok(summary)
    }
}
