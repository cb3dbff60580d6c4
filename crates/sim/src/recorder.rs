//! The run directory: resolved config, CSV time series, events, `meta.json` and
//! `summary.json`. Used by the in-process driver and by world-sim alike.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use agent_pipeline::AgentState;
use rigidity::Vec3;
use rigidity::weights::{Clearances, PairWeight, pair_weights_from, weighted_framework};
use scenario::Scenario;
use serde::Serialize;
use world::World;

use std::sync::mpsc;
use std::thread::JoinHandle;

use crate::mcap_log::{
    AgentMsg, AgentsMsg, EventMsg, McapLog, PairMsg, RigidityMsg, RobotMsg, TruthMsg, WeightsMsg,
    scene,
};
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
            writer: csv::Writer::from_writer(BufWriter::with_capacity(1 << 20, file)),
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

    /// A row of a time and numbers (NaN: an empty field), formatted with ryu: exact
    /// round trip, no allocation per field.
    fn numbers(&mut self, time: &str, values: &[f64]) -> Result<(), SimError> {
        let fail = |source| SimError::Csv {
            path: self.path.clone(),
            source,
        };
        self.writer.write_field(time).map_err(fail)?;
        let mut buffer = ryu::Buffer::new();
        for &v in values {
            let integral;
            let field = if !v.is_finite() {
                ""
            } else if v.fract() == 0.0 && v.abs() < 1e15 {
                // Counts (and whole numbers) as integers: "13", not "13.0".
                integral = (v as i64).to_string();
                &integral
            } else {
                buffer.format_finite(v)
            };
            self.writer
                .write_field(field)
                .map_err(|source| SimError::Csv {
                    path: self.path.clone(),
                    source,
                })?;
        }
        self.writer
            .write_record(None::<&[u8]>)
            .map_err(|source| SimError::Csv {
                path: self.path.clone(),
                source,
            })
    }

    fn flush(&mut self) -> Result<(), SimError> {
        self.writer.flush().map_err(io(&self.path))
    }
}

/// One logged instant, owned, for the writer thread.
struct Sample {
    time: f64,
    positions: Vec<Vec3>,
    references: Vec<Vec3>,
    velocities: Vec<Vec3>,
    /// Pair u < v: W and its factors (α, β, γa, γb).
    pairs: Vec<(usize, usize, f64, [f64; 4])>,
    /// Per agent id: its state (live agents only) and command.
    agents: Vec<Option<(AgentState, Vec3)>>,
    figures: [f64; 4],
    edges: usize,
}

/// What the simulation thread hands over at a logged instant: copies of the state, no
/// computation (the truth figures are computed on the writer thread).
struct Snapshot {
    time: f64,
    positions: Vec<Vec3>,
    references: Vec<Vec3>,
    velocities: Vec<Vec3>,
    clearances: Clearances,
    /// Per agent id, its last broadcast.
    states: Vec<Option<AgentState>>,
    commands: Vec<Vec3>,
    live: Vec<bool>,
}

/// The summary's time series, accumulated on the writer thread.
#[derive(Default)]
struct Accumulators {
    lambda7: Vec<f64>,
    gap: Vec<f64>,
    e_lambda: Vec<f64>,
    e_lambda_rel: Vec<f64>,
    position_error: Vec<f64>,
    position_error_max: f64,
    tracking_error: Vec<f64>,
    tracking_error_max: f64,
}

/// Snapshots handed over together: one wake-up of the writer thread per batch instead of
/// one per logged instant (at 50 Hz, half a second of logs).
const BATCH: usize = 25;

enum Job {
    Samples(Vec<Snapshot>),
    /// Write the events, close every file.
    Finish(Vec<(f64, String, String)>),
}

/// The files a run writes, owned by the writer thread so that formatting never slows
/// the simulation loop.
struct Files {
    rigidity: Table,
    truth: Table,
    agents: Table,
    weights: Table,
    mcap: McapLog,
    dir: PathBuf,
    world: scenario::WorldConfig,
    log_hz: f64,
    rows_since_flush: usize,
    samples: usize,
    row: Vec<f64>,
    scenario: Scenario,
    stats: Accumulators,
}

/// Rate of the 3D scene in `run.mcap`, Hz (at most the log rate).
const SCENE_HZ: f64 = 10.0;

impl Files {
    fn write(&mut self, s: &Sample) -> Result<(), SimError> {
        let t = format!("{:.6}", s.time);
        let [lambda7, lambda8, e_lambda, e_rel] = s.figures;
        let hats: Vec<Option<f64>> = s
            .agents
            .iter()
            .map(|a| a.map(|(st, _)| st.lambda7_hat))
            .collect();

        self.row.clear();
        self.row.extend([
            lambda7,
            lambda8,
            lambda8 - lambda7,
            s.edges as f64,
            e_lambda,
            e_rel,
        ]);
        self.row.extend(hats.iter().map(|h| h.unwrap_or(f64::NAN)));
        self.rigidity.numbers(&t, &self.row)?;

        self.row.clear();
        for ((r, p), v) in s.references.iter().zip(&s.positions).zip(&s.velocities) {
            self.row
                .extend([r.x, r.y, r.z, p.x, p.y, p.z, v.x, v.y, v.z]);
        }
        self.truth.numbers(&t, &self.row)?;

        self.row.clear();
        for a in &s.agents {
            match a {
                Some((st, c)) => {
                    let (p, v) = (st.position, st.eigenvector);
                    self.row
                        .extend([p.x, p.y, p.z, v.x, v.y, v.z, st.lambda7_hat, c.x, c.y, c.z]);
                }
                None => self.row.extend([f64::NAN; 10]),
            }
        }
        self.agents.numbers(&t, &self.row)?;

        self.row.clear();
        for &(_, _, w, f) in &s.pairs {
            self.row.push(w);
            self.row.extend(f);
        }
        self.weights.numbers(&t, &self.row)?;

        let time = s.time;
        self.mcap.write(
            "/rigidity",
            time,
            &RigidityMsg {
                t: time,
                lambda7,
                lambda8,
                lambda_gap: lambda8 - lambda7,
                edges: s.edges,
                e_lambda,
                e_lambda_rel: e_rel,
                lambda7_hat: &hats,
            },
        )?;
        let robots: Vec<RobotMsg> = (0..s.positions.len())
            .map(|i| RobotMsg {
                id: i,
                reference: (&s.references[i]).into(),
                position: (&s.positions[i]).into(),
                velocity: (&s.velocities[i]).into(),
            })
            .collect();
        self.mcap.write(
            "/truth",
            time,
            &TruthMsg {
                t: time,
                robots: &robots,
            },
        )?;
        let agents: Vec<AgentMsg> = s
            .agents
            .iter()
            .enumerate()
            .filter_map(|(i, a)| {
                let (st, c) = a.as_ref()?;
                Some(AgentMsg {
                    id: i,
                    position_hat: (&st.position).into(),
                    eigenvector_hat: (&st.eigenvector).into(),
                    lambda7_hat: st.lambda7_hat,
                    command: c.into(),
                })
            })
            .collect();
        self.mcap.write(
            "/agents",
            time,
            &AgentsMsg {
                t: time,
                agents: &agents,
            },
        )?;
        let pairs: Vec<PairMsg> = s
            .pairs
            .iter()
            .map(
                |&(u, v, w, [alpha, beta, gamma_range, gamma_los])| PairMsg {
                    u,
                    v,
                    w,
                    alpha,
                    beta,
                    gamma_range,
                    gamma_los,
                },
            )
            .collect();
        self.mcap.write(
            "/weights",
            time,
            &WeightsMsg {
                t: time,
                pairs: &pairs,
            },
        )?;
        // The 3D scene is for looking at: SCENE_HZ is smooth in Foxglove and keeps the
        // file small; the data channels keep the full log rate.
        let every = (self.log_hz / SCENE_HZ).round().max(1.0) as usize;
        if self.samples.is_multiple_of(every) {
            let links: Vec<(usize, usize, f64)> =
                s.pairs.iter().map(|&(u, v, w, _)| (u, v, w)).collect();
            self.mcap.write(
                "/scene",
                time,
                &scene(time, &self.world, &s.positions, &links),
            )?;
        }
        self.samples += 1;

        // Flush about once a second, so little is lost if the process is killed.
        self.rows_since_flush += 1;
        if self.rows_since_flush as f64 >= self.log_hz {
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

    fn finish(&mut self, events: Vec<(f64, String, String)>) -> Result<(), SimError> {
        self.flush()?;
        let mut table = Table::create(
            &self.dir,
            "events.csv",
            &header(&["t_s", "event", "detail"], std::iter::empty()),
        )?;
        for (time, event, detail) in &events {
            self.mcap.write(
                "/events",
                *time,
                &EventMsg {
                    t: *time,
                    event,
                    detail,
                },
            )?;
            table.row([format!("{time:.6}"), event.clone(), detail.clone()])?;
        }
        table.flush()?;
        self.mcap.finish()
    }

    /// The writer thread: every job in order; the first error ends it and is returned.
    fn run(mut self, jobs: mpsc::Receiver<Job>) -> Result<Accumulators, SimError> {
        for job in jobs {
            match job {
                Job::Samples(batch) => {
                    for snapshot in &batch {
                        let sample = self.evaluate(snapshot)?;
                        self.write(&sample)?;
                    }
                }
                Job::Finish(events) => {
                    self.finish(events)?;
                    return Ok(self.stats);
                }
            }
        }
        // The recorder went away without finishing (a panic): keep what was written.
        self.flush()?;
        Ok(self.stats)
    }

    /// The truth at a logged instant against the agents' estimates: true λ7 of the live
    /// team's weighted framework, e_λ, position and tracking errors.
    fn evaluate(&mut self, snap: &Snapshot) -> Result<Sample, SimError> {
        let time = snap.time;
        let positions = &snap.positions;
        let n = positions.len();
        let state = |i: usize| snap.states.get(i).copied().flatten();
        let pairs = pair_weights_from(&self.scenario.weights, positions, &snap.clearances, false);

        // The live team's framework (everyone, unless an agent process died).
        let live: Vec<usize> = (0..n).filter(|&i| snap.live[i]).collect();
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
        let origin = if snap.live[special] { special } else { live[0] };
        let errors: Vec<f64> = live
            .iter()
            .filter(|&&i| i != origin)
            .filter_map(|&i| {
                let estimated = state(i)?.position - state(origin)?.position;
                Some((estimated - (positions[i] - positions[origin])).norm())
            })
            .collect();
        let tracking = mean(
            &snap
                .references
                .iter()
                .zip(positions)
                .map(|(r, p)| (r - p).norm())
                .collect::<Vec<_>>(),
        );

        let st = &mut self.stats;
        st.lambda7.push(lambda7);
        st.gap.push(lambda8 - lambda7);
        st.tracking_error.push(tracking);
        st.tracking_error_max = st.tracking_error_max.max(tracking);
        if time >= self.scenario.controller.warmup {
            st.e_lambda.push(e_lambda);
            st.e_lambda_rel.push(e_lambda_rel);
            st.position_error.push(mean(&errors));
            st.position_error_max = st.position_error_max.max(max(&errors));
        }
        Ok(Sample {
            time,
            references: snap.references.clone(),
            velocities: snap.velocities.clone(),
            pairs: pairs
                .iter()
                .map(|p| {
                    let f = p.factors;
                    (
                        p.u,
                        p.v,
                        p.weight,
                        [f.alpha, f.beta, f.gamma_range, f.gamma_los],
                    )
                })
                .collect(),
            agents: (0..n)
                .map(|i| {
                    Some((
                        state(i).filter(|_| snap.live[i])?,
                        snap.commands.get(i).copied().unwrap_or_default(),
                    ))
                })
                .collect(),
            positions: positions.clone(),
            figures: [lambda7, lambda8, e_lambda, e_lambda_rel],
            edges,
        })
    }
}

/// The fixed columns of `rigidity.csv`; `lambda7_hat_<i>` per agent follow.
pub const RIGIDITY_COLUMNS: [&str; 7] = [
    "t_s",
    "lambda7",
    "lambda8",
    "lambda_gap",
    "edges",
    "e_lambda",
    "e_lambda_rel",
];

/// Per-robot columns of `truth.csv`, as `robot<i>_<quantity>`.
pub const TRUTH_QUANTITIES: [&str; 9] = [
    "ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps",
];

/// Per-agent columns of `agents.csv`, as `agent<i>_<quantity>`.
pub const AGENT_QUANTITIES: [&str; 10] = [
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
];

/// Per-pair columns of `weights.csv`, as `<quantity>_<u>_<v>`.
pub const WEIGHT_QUANTITIES: [&str; 5] = ["w", "alpha", "beta", "gamma_range", "gamma_los"];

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

/// Samples the truth against the agents' estimates at the log rate, accumulates the
/// summary, and writes the run directory.
pub struct Recorder {
    scenario: Scenario,
    dir: PathBuf,
    meta: Meta,
    jobs: Option<mpsc::SyncSender<Job>>,
    writer: Option<JoinHandle<Result<Accumulators, SimError>>>,
    /// The writer thread's accumulators, once it has finished.
    stats: Option<Accumulators>,
    /// Snapshots not yet handed over (fewer than a batch).
    pending: Vec<Snapshot>,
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
                &RIGIDITY_COLUMNS,
                (0..n).map(|i| format!("lambda7_hat_{i}")),
            ),
        )?;
        let truth = Table::create(
            dir,
            "truth.csv",
            &header(
                &["t_s"],
                (0..n).flat_map(|i| TRUTH_QUANTITIES.map(|q| format!("robot{i}_{q}"))),
            ),
        )?;
        let agents = Table::create(
            dir,
            "agents.csv",
            &header(
                &["t_s"],
                (0..n).flat_map(|i| AGENT_QUANTITIES.map(|q| format!("agent{i}_{q}"))),
            ),
        )?;
        let weights = Table::create(
            dir,
            "weights.csv",
            &header(
                &["t_s"],
                rigidity::complete_graph(n)
                    .into_iter()
                    .flat_map(|[u, v]| WEIGHT_QUANTITIES.map(|q| format!("{q}_{u}_{v}"))),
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
        let files = Files {
            rigidity,
            truth,
            agents,
            weights,
            mcap: McapLog::create(dir)?,
            dir: dir.to_owned(),
            world: scenario.world.clone(),
            log_hz: scenario.rates.log_hz,
            rows_since_flush: 0,
            samples: 0,
            row: Vec::new(),
            scenario: scenario.clone(),
            stats: Accumulators {
                position_error_max: f64::NAN,
                tracking_error_max: f64::NAN,
                ..Accumulators::default()
            },
        };
        // Bounded (a few MB of samples): a writer that falls far behind then slows the
        // loop instead of growing memory without end.
        let (jobs, receiver) = mpsc::sync_channel(8192 / BATCH);
        let writer = std::thread::Builder::new()
            .name("recorder".to_owned())
            .spawn(move || files.run(receiver))
            .map_err(io(dir))?;
        let recorder = Self {
            scenario: scenario.clone(),
            dir: dir.to_owned(),
            meta,
            jobs: Some(jobs),
            writer: Some(writer),
            stats: None,
            pending: Vec::with_capacity(BATCH),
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
    /// (`states` in any order, at most one per agent id) and their commands. Only copies
    /// the state; every figure is computed on the writer thread.
    pub fn log(
        &mut self,
        world: &World,
        states: &[AgentState],
        commands: &[Vec3],
    ) -> Result<(), SimError> {
        let n = world.n();
        let mut by_id = vec![None; n];
        for s in states.iter().filter(|s| s.id < n) {
            by_id[s.id] = Some(*s);
        }
        let snapshot = Snapshot {
            time: world.time(),
            positions: world.positions(),
            references: world.references().to_vec(),
            velocities: world.velocities(),
            clearances: world.clearances(),
            states: by_id,
            commands: commands.to_vec(),
            live: self.live.clone(),
        };
        self.pending.push(snapshot);
        if self.pending.len() >= BATCH {
            let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH));
            self.send(Job::Samples(batch))?;
        }
        Ok(())
    }

    /// Hands a job to the writer thread; if it stopped on an error, returns that error.
    fn send(&mut self, job: Job) -> Result<(), SimError> {
        let delivered = self
            .jobs
            .as_ref()
            .is_some_and(|jobs| jobs.send(job).is_ok());
        if delivered {
            Ok(())
        } else {
            self.join_writer()
        }
    }

    fn join_writer(&mut self) -> Result<(), SimError> {
        self.jobs = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(result)) => {
                self.stats = Some(result?);
                Ok(())
            }
            Some(Err(_)) => Err(SimError::Io {
                path: self.dir.clone(),
                source: std::io::Error::other("the recorder thread panicked"),
            }),
            None => Ok(()),
        }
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
        let rest = std::mem::take(&mut self.pending);
        self.send(Job::Samples(rest))?;
        self.send(Job::Finish(rows))?;
        self.join_writer()?;

        let st = self.stats.take().expect("the writer thread finished");
        let lambda_min = self.scenario.potential.lambda_min;
        let below = st.lambda7.iter().filter(|&&l| l <= lambda_min).count();
        let duration_s = world.time();
        let summary = Summary {
            scenario: self.scenario.name.clone(),
            seed: self.scenario.seed,
            estimator: self.scenario.estimator.mode.as_str().to_owned(),
            completed: *exit == ExitReason::Completed,
            exit_reason: exit.describe(),
            lambda_min,
            lambda7_min: st.lambda7.iter().copied().fold(f64::INFINITY, f64::min),
            lambda7_below_min_fraction: below as f64 / st.lambda7.len().max(1) as f64,
            lambda_gap_min: st.gap.iter().copied().fold(f64::INFINITY, f64::min),
            e_lambda_mean: mean(&st.e_lambda),
            e_lambda_p95: percentile(&st.e_lambda, 0.95),
            e_lambda_rel_mean: mean(&st.e_lambda_rel),
            e_lambda_rel_p95: percentile(&st.e_lambda_rel, 0.95),
            position_error_mean: mean(&st.position_error),
            position_error_max: st.position_error_max,
            tracking_error_mean: mean(&st.tracking_error),
            tracking_error_max: st.tracking_error_max,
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

        let path = self.dir.join("summary.json");
        let text = serde_json::to_string_pretty(&summary).expect("summary serializes");
        std::fs::write(&path, text + "\n").map_err(io(&path))?;
        self.meta.end_utc = Some(crate::utc_iso());
        self.meta.exit_reason = Some(exit.describe());
        self.write_meta()?;
        Ok(summary)
    }
}
