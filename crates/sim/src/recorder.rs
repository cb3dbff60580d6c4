//! The recorder: samples the truth against the agents' estimates at the log rate and
//! writes the run directory (the formats of crate `rundir`) on a writer thread. Used by
//! the in-process driver and by world-sim alike, through the one drive loop; it reads the
//! world, so it lives here and not in `rundir`, which `swarm report` reads with.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc;
use std::thread::JoinHandle;

use messages::{AgentState, Vec3};
use rigidity::weights::{Clearances, PairWeight, pair_weights_from, weighted_framework};
use scenario::Scenario;
use world::{Event, EventKind, World};

use rundir::mcap_log::{
    AgentRecord, AgentsRecord, EventRecord, LiveSink, McapLog, OperatorMark, PairRecord,
    RigidityRecord, RobotRecord, TruthRecord, WeightsRecord, scene,
};
use rundir::metrics::{Accumulator, Estimate, InstantInput, instant_figures};
use rundir::schema::{
    AGENTS_CSV, CONFIG_TOML, EVENT_COLUMNS, EVENTS_CSV, META_JSON, RIGIDITY_CSV, SUMMARY_JSON,
    TRUTH_CSV, WEIGHT_COLUMNS, WEIGHTS_CSV, agents_header, rigidity_header, truth_header,
};
use rundir::table::Table;
use rundir::{ExitReason, MessageStats, Meta, RunCounts, RunDirError, Summary, meta};

mod front;
pub use front::*;

/// One logged instant, owned, for the writer thread.
struct Sample {
    time: f64,
    positions: Vec<Vec3>,
    references: Vec<Vec3>,
    velocities: Vec<Vec3>,
    /// Sensed pair u < v (within sensing range): W and its factors (α, β, γa, γb).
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

/// Snapshots handed over together: one wake-up of the writer thread per batch instead of
/// one per logged instant (at 50 Hz, half a second of logs).
const BATCH: usize = 25;

enum Job {
    Samples(Vec<Snapshot>),
    /// Events as they happen: appended to `events.csv` (flushed at once) and `run.mcap`.
    Events(Vec<Event>),
    /// Close every file.
    Finish,
}

/// The files a run writes, owned by the writer thread so that formatting never slows
/// the simulation loop.
struct Files {
    rigidity: Table,
    truth: Table,
    agents: Table,
    weights: Table,
    events: Table,
    mcap: McapLog,
    dir: PathBuf,
    rows_since_flush: usize,
    samples: usize,
    row: Vec<f64>,
    scenario: Scenario,
    stats: Accumulator,
}

/// The writer runs behind the loop (a bounded channel in between): on a busy machine the
/// loop, and in realtime the agents' steps, come first. Linux nice values are per thread.
fn lower_this_threads_priority() {
    // SAFETY: setpriority on the calling thread (who = 0) only changes its nice value.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

/// Rate of the 3D scene in `run.mcap`, Hz (at most the log rate).
const SCENE_HZ: f64 = 10.0;

impl Files {
    /// One logged instant into every file.
    fn write(&mut self, s: &Sample) -> Result<(), RunDirError> {
        let hats: Vec<Option<f64>> = s
            .agents
            .iter()
            .map(|a| a.map(|(st, _)| st.estimates.lambda7_hat))
            .collect();
        let hats8: Vec<Option<f64>> = s
            .agents
            .iter()
            .map(|a| a.map(|(st, _)| st.estimates.lambda8_hat))
            .collect();
        self.write_csv(s, &hats, &hats8)?;
        self.write_mcap(s, &hats, &hats8)?;
        self.samples += 1;
        // Flush about once a second, so little is lost if the process is killed.
        self.rows_since_flush += 1;
        if self.rows_since_flush as f64 >= self.scenario.rates.log_hz {
            self.rows_since_flush = 0;
            self.flush()?;
        }
        Ok(())
    }

    /// The instant's row of each CSV (one per sensed pair in `weights.csv`).
    fn write_csv(
        &mut self,
        s: &Sample,
        hats: &[Option<f64>],
        hats8: &[Option<f64>],
    ) -> Result<(), RunDirError> {
        let t = format!("{:.6}", s.time);
        let [lambda7, lambda8, e_lambda, e_rel] = s.figures;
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
        self.row.extend(hats8.iter().map(|h| h.unwrap_or(f64::NAN)));
        self.row.extend(
            s.agents
                .iter()
                .map(|a| a.map_or(f64::NAN, |(st, _)| st.estimates.lambda7_bound)),
        );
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
                    self.row.extend([
                        p.x,
                        p.y,
                        p.z,
                        v.x,
                        v.y,
                        v.z,
                        st.estimates.lambda7_hat,
                        c.x,
                        c.y,
                        c.z,
                    ]);
                }
                None => self.row.extend([f64::NAN; 10]),
            }
        }
        self.agents.numbers(&t, &self.row)?;

        for &(u, v, w, f) in &s.pairs {
            self.row.clear();
            self.row.extend([u as f64, v as f64, w]);
            self.row.extend(f);
            self.weights.numbers(&t, &self.row)?;
        }
        Ok(())
    }

    /// The instant's messages of `run.mcap`, and its 3D scene at [`SCENE_HZ`].
    fn write_mcap(
        &mut self,
        s: &Sample,
        hats: &[Option<f64>],
        hats8: &[Option<f64>],
    ) -> Result<(), RunDirError> {
        let [lambda7, lambda8, e_lambda, e_rel] = s.figures;
        let time = s.time;
        self.mcap.write(
            "/rigidity",
            time,
            &RigidityRecord {
                t: time,
                lambda7,
                lambda8,
                lambda_gap: lambda8 - lambda7,
                edges: s.edges,
                e_lambda,
                e_lambda_rel: e_rel,
                lambda7_hat: hats,
                lambda8_hat: hats8,
            },
        )?;
        let robots: Vec<RobotRecord> = (0..s.positions.len())
            .map(|i| RobotRecord {
                id: i,
                reference: (&s.references[i]).into(),
                position: (&s.positions[i]).into(),
                velocity: (&s.velocities[i]).into(),
            })
            .collect();
        self.mcap.write(
            "/truth",
            time,
            &TruthRecord {
                t: time,
                robots: &robots,
            },
        )?;
        let agents: Vec<AgentRecord> = s
            .agents
            .iter()
            .enumerate()
            .filter_map(|(i, a)| {
                let (st, c) = a.as_ref()?;
                Some(AgentRecord {
                    id: i,
                    position_hat: (&st.position).into(),
                    eigenvector_hat: (&st.eigenvector).into(),
                    lambda7_hat: st.estimates.lambda7_hat,
                    command: c.into(),
                })
            })
            .collect();
        self.mcap.write(
            "/agents",
            time,
            &AgentsRecord {
                t: time,
                agents: &agents,
            },
        )?;
        let pairs: Vec<PairRecord> = s
            .pairs
            .iter()
            .map(
                |&(u, v, w, [alpha, beta, gamma_range, gamma_los])| PairRecord {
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
            &WeightsRecord {
                t: time,
                pairs: &pairs,
            },
        )?;
        // The 3D scene is for looking at: SCENE_HZ is smooth in Foxglove and keeps the
        // file small; the data channels keep the full log rate.
        let every = (self.scenario.rates.log_hz / SCENE_HZ).round().max(1.0) as usize;
        if self.samples.is_multiple_of(every) {
            let links: Vec<(usize, usize, f64)> =
                s.pairs.iter().map(|&(u, v, w, _)| (u, v, w)).collect();
            let operators: Vec<OperatorMark> = self
                .scenario
                .operators
                .iter()
                .filter(|op| op.agent < s.positions.len())
                .map(|op| OperatorMark {
                    agent: op.agent,
                    input: world::operator_input(op, time, &s.positions[op.agent]),
                    target: world::operator_target(op, time),
                })
                .collect();
            let scene = scene(time, &self.scenario, &s.positions, &links, &operators);
            self.mcap.write_scene(time, &scene)?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RunDirError> {
        self.rigidity.flush()?;
        self.truth.flush()?;
        self.agents.flush()?;
        self.weights.flush()
    }

    fn finish(&mut self) -> Result<(), RunDirError> {
        self.flush()?;
        self.mcap.finish()
    }

    /// Events are rare and what a reader of a killed run needs most: each batch reaches
    /// the disk at once.
    fn write_events(&mut self, events: &[Event]) -> Result<(), RunDirError> {
        for e in events {
            let subject = e.kind.subject();
            self.mcap.write(
                "/events",
                e.time,
                &EventRecord {
                    t: e.time,
                    event: e.kind.name(),
                    subject: &subject,
                    detail: &e.detail,
                },
            )?;
            let time = format!("{:.6}", e.time);
            self.events
                .row([time.as_str(), e.kind.name(), &subject, &e.detail])?;
        }
        self.events.flush()
    }

    /// The writer thread: every job in order; the first error ends it and is returned.
    fn run(mut self, jobs: mpsc::Receiver<Job>) -> Result<Accumulator, RunDirError> {
        for job in jobs {
            match job {
                Job::Samples(batch) => {
                    for snapshot in &batch {
                        let sample = self.evaluate(snapshot)?;
                        self.write(&sample)?;
                    }
                }
                Job::Events(events) => self.write_events(&events)?,
                Job::Finish => {
                    self.finish()?;
                    return Ok(self.stats);
                }
            }
        }
        // The recorder went away without finishing (a panic): keep what was written.
        self.flush()?;
        Ok(self.stats)
    }

    /// The truth at a logged instant against the agents' estimates: true λ7 of the live
    /// team's weighted framework, then the figures of [`instant_figures`].
    fn evaluate(&mut self, snap: &Snapshot) -> Result<Sample, RunDirError> {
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
        let diverged = || RunDirError::Diverged {
            time,
            dir: self.dir.clone(),
        };
        // Fewer than three live robots have no λ7 (3n − 6 < 2 non-trivial modes): not a
        // rigid team, but not a divergence either.
        let (lambda7, lambda8) = if live_positions.len() < 3 {
            (0.0, 0.0)
        } else {
            let eigenvalues = weighted_framework(live_positions, &live_pairs)
                .map_err(|_| diverged())?
                .eigenvalues();
            match eigenvalues.get(6..8) {
                Some(&[lambda7, lambda8]) => (lambda7, lambda8),
                _ => return Err(diverged()),
            }
        };
        let edges = live_pairs.iter().filter(|p| p.weight > 0.0).count();
        // A joining agent's broadcast holds no estimate yet.
        let estimates: Vec<Option<Estimate>> = (0..n)
            .map(|i| {
                state(i).filter(|s| s.joined).map(|s| Estimate {
                    position: s.position,
                    lambda7_hat: s.estimates.lambda7_hat,
                    lambda8_hat: s.estimates.lambda8_hat,
                    lambda7_bound: s.estimates.lambda7_bound,
                })
            })
            .collect();
        let input = InstantInput {
            time,
            lambda7,
            lambda8,
            positions,
            references: &snap.references,
            live: &snap.live,
            estimates: &estimates,
            special: self.scenario.agents.special,
            lambda_min: self.scenario.potential.lambda_min,
        };
        let figures = instant_figures(&input);
        self.stats.push(&input, &figures);
        Ok(Sample {
            time,
            references: snap.references.clone(),
            velocities: snap.velocities.clone(),
            pairs: pairs
                .iter()
                .filter(|p| p.factors.gamma_range > 0.0)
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
                        state(i).filter(|s| snap.live[i] && s.joined)?,
                        snap.commands.get(i).copied().unwrap_or_default(),
                    ))
                })
                .collect(),
            positions: positions.clone(),
            figures: [lambda7, lambda8, figures.e_lambda, figures.e_lambda_rel],
            edges,
        })
    }
}
