use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use rigidity::weights::{pair_weights, weighted_framework};

use crate::summary::{max, mean, percentile};
use agent_pipeline::AgentState;
use world::World;

use crate::summary::MessageStats;
use crate::{ExitReason, SimError, Summary};
use scenario::Scenario;

/// Samples the truth against the agents' estimates at the log rate, accumulates the
/// summary, and writes `config.toml`, `rigidity.csv` and `summary.json`.
pub struct Recorder {
    scenario: Scenario,
    dir: PathBuf,
    rigidity_csv: csv::Writer<BufWriter<File>>,
    truth_csv: csv::Writer<BufWriter<File>>,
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

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_owned(),
        source,
    }
}

impl Recorder {
    pub fn create(scenario: &Scenario, dir: &Path) -> Result<Self, SimError> {
        let config_path = dir.join("config.toml");
        std::fs::write(&config_path, scenario.to_toml()).map_err(io(&config_path))?;
        let csv_path = dir.join("rigidity.csv");
        let file = File::create(&csv_path).map_err(io(&csv_path))?;
        let mut rigidity_csv = csv::Writer::from_writer(BufWriter::new(file));
        let mut header: Vec<String> = [
            "t_s",
            "lambda7",
            "lambda8",
            "lambda_gap",
            "edges",
            "e_lambda",
            "e_lambda_rel",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        header.extend((0..scenario.n()).map(|i| format!("lambda7_hat_{i}")));
        rigidity_csv
            .write_record(&header)
            .map_err(|source| SimError::Csv {
                path: csv_path.clone(),
                source,
            })?;
        let truth_path = dir.join("truth.csv");
        let file = File::create(&truth_path).map_err(io(&truth_path))?;
        let mut truth_csv = csv::Writer::from_writer(BufWriter::new(file));
        let mut header = vec!["t_s".to_owned()];
        for i in 0..scenario.n() {
            for quantity in [
                "ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps",
            ] {
                header.push(format!("robot{i}_{quantity}"));
            }
        }
        truth_csv
            .write_record(&header)
            .map_err(|source| SimError::Csv {
                path: truth_path.clone(),
                source,
            })?;
        Ok(Self {
            scenario: scenario.clone(),
            dir: dir.to_owned(),
            rigidity_csv,
            truth_csv,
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
            live: vec![true; scenario.n()],
        })
    }

    /// Marks an agent whose process died: from now on the truth figures are those of
    /// the live team (the dead agent's robot is still in `truth.csv`).
    pub fn agent_died(&mut self, agent: usize) {
        if let Some(alive) = self.live.get_mut(agent) {
            *alive = false;
        }
    }

    /// One logged instant: truth now against the estimates the agents broadcast last
    /// (`states` in any order, one per agent id).
    pub fn log(&mut self, world: &World, states: &[AgentState]) -> Result<(), SimError> {
        let time = world.time();
        let positions = world.positions();
        let live: Vec<usize> = (0..positions.len()).filter(|&i| self.live[i]).collect();
        let state = |i: usize| states.iter().find(|s| s.id == i);
        let live_positions: Vec<_> = live.iter().map(|&i| positions[i]).collect();
        let pairs = pair_weights(&self.scenario.weights, &live_positions, world.obstacles());
        let edges = pairs.iter().filter(|p| p.weight > 0.0).count();
        let diverged = || SimError::Diverged {
            time,
            dir: self.dir.clone(),
        };
        let spectrum = weighted_framework(live_positions.clone(), &pairs)
            .map_err(|_| diverged())?
            .spectrum();
        let lambda7 = spectrum.lambda7();
        let lambda8 = spectrum.lambda8().ok_or_else(diverged)?;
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
                let real = positions[i] - positions[origin];
                Some((estimated - real).norm())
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

        let mut row = vec![
            format!("{time:.6}"),
            lambda7.to_string(),
            lambda8.to_string(),
            (lambda8 - lambda7).to_string(),
            edges.to_string(),
            e_lambda.to_string(),
            e_lambda_rel.to_string(),
        ];
        row.extend((0..positions.len()).map(|i| match state(i) {
            Some(s) if self.live[i] => s.lambda7_hat.to_string(),
            _ => String::new(),
        }));
        let path = self.dir.join("rigidity.csv");
        self.rigidity_csv
            .write_record(&row)
            .map_err(|source| SimError::Csv { path, source })?;

        let mut truth = vec![format!("{time:.6}")];
        for ((r, p), v) in world
            .references()
            .iter()
            .zip(&positions)
            .zip(world.velocities())
        {
            truth.extend(
                [r.x, r.y, r.z, p.x, p.y, p.z, v.x, v.y, v.z]
                    .iter()
                    .map(f64::to_string),
            );
        }
        let path = self.dir.join("truth.csv");
        self.truth_csv
            .write_record(&truth)
            .map_err(|source| SimError::Csv { path, source })
    }

    /// Per-tick figures that are cheap: the sensed edge count.
    pub fn after_tick(&mut self, world: &World) {
        let edges = world.sensed().iter().filter(|&&s| s).count() as u64;
        self.edges_min = self.edges_min.min(edges);
        self.edges_max = self.edges_max.max(edges);
    }

    /// Records an event other than a collision (those come from the world), e.g. an agent
    /// process that died.
    pub fn event(&mut self, time: f64, event: &str, detail: String) {
        self.events.push((time, event.to_owned(), detail));
    }

    /// Flushes the CSV and writes `events.csv` and `summary.json`; `messages` adds the
    /// multi-process runtime's message figures.
    pub fn finish(
        mut self,
        world: &World,
        wall_s: f64,
        exit: &ExitReason,
        messages: Option<MessageStats>,
    ) -> Result<Summary, SimError> {
        let csv_path = self.dir.join("rigidity.csv");
        self.rigidity_csv.flush().map_err(io(&csv_path))?;
        let truth_path = self.dir.join("truth.csv");
        self.truth_csv.flush().map_err(io(&truth_path))?;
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
        let events_path = self.dir.join("events.csv");
        let mut events = csv::Writer::from_path(&events_path).map_err(|source| SimError::Csv {
            path: events_path.clone(),
            source,
        })?;
        let csv_err = |source| SimError::Csv {
            path: events_path.clone(),
            source,
        };
        events
            .write_record(["t_s", "event", "detail"])
            .map_err(csv_err)?;
        let mut rows: Vec<(f64, String, String)> = world
            .collisions()
            .iter()
            .map(|c| (c.time, "collision".to_owned(), c.what.clone()))
            .collect();
        rows.append(&mut self.events);
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (time, event, detail) in rows {
            events
                .write_record([format!("{time:.6}"), event, detail])
                .map_err(csv_err)?;
        }
        events.flush().map_err(io(&events_path))?;
        let path = self.dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary).expect("summary serializes");
        std::fs::write(&path, text + "\n").map_err(io(&path))?;
        Ok(summary)
    }
}
