use super::*;

/// Samples the truth against the agents' estimates at the log rate, accumulates the
/// summary, and writes the run directory.
pub struct Recorder {
    scenario: Scenario,
    dir: PathBuf,
    meta: Meta,
    jobs: Option<mpsc::SyncSender<Job>>,
    writer: Option<JoinHandle<Result<Accumulator, RunDirError>>>,
    /// The writer thread's accumulator, once it has finished.
    stats: Option<Accumulator>,
    /// Snapshots not yet handed over (fewer than a batch).
    pending: Vec<Snapshot>,
    edges_min: u64,
    edges_max: u64,
    /// Every event so far (the world's, collisions, agent deaths), in the order recorded.
    events: Vec<Event>,
    /// How many of the world's events and collisions are in `events` already.
    world_events_seen: usize,
    collisions_seen: usize,
    /// How many of `events` the writer thread has been handed.
    events_sent: usize,
    /// Per agent: how many robots it counted alive at the last logged instant.
    counted: Vec<usize>,
    /// Per agent: the newest heartbeat of each robot its broadcasts carried (a message
    /// carries a window of them in a large team: `messages::compact`).
    heard: Vec<[f64; messages::MAX_TEAM]>,
    /// Per agent: whether its last broadcast said it holds position, unable to restore
    /// rigidity.
    holding: Vec<bool>,
}

impl Recorder {
    /// Creates the run directory's files.
    /// `live`: where every message of `run.mcap` is mirrored as it is written (`--live`).
    pub fn create(
        scenario: &Scenario,
        dir: &Path,
        mode: rundir::RunMode,
        run_id: Option<&str>,
        live: Option<Arc<dyn LiveSink>>,
    ) -> Result<Self, RunDirError> {
        std::fs::create_dir_all(dir).map_err(RunDirError::io(dir))?;
        let config_path = dir.join(CONFIG_TOML);
        let resolved = scenario.to_toml();
        // A launcher may have written the same resolved file already (every process of
        // the run loads it); rewriting identical bytes is harmless.
        std::fs::write(&config_path, &resolved).map_err(RunDirError::io(&config_path))?;
        let n = scenario.n();
        let rigidity = Table::create(dir, RIGIDITY_CSV, &rigidity_header(n))?;
        let truth = Table::create(dir, TRUTH_CSV, &truth_header(n))?;
        let agents = Table::create(dir, AGENTS_CSV, &agents_header(n))?;
        let weights = Table::create(dir, WEIGHTS_CSV, &WEIGHT_COLUMNS.map(str::to_owned))?;
        let events = Table::create(dir, EVENTS_CSV, &EVENT_COLUMNS.map(str::to_owned))?;
        let meta = Meta {
            version: env!("CARGO_PKG_VERSION"),
            git_commit: option_env!("RIGIDSWARM_GIT_COMMIT"),
            scenario: scenario.name.clone(),
            seed: scenario.seed,
            mode,
            run_id: run_id.map(str::to_owned),
            config_hash: format!("{:016x}", scenario.config_hash()),
            host: meta::host_name(),
            start_utc: meta::utc_iso(),
            end_utc: None,
            exit_reason: None,
        };
        let files = Files {
            rigidity,
            truth,
            agents,
            weights,
            events,
            mcap: McapLog::create(dir, live)?,
            dir: dir.to_owned(),
            rows_since_flush: 0,
            samples: 0,
            row: Vec::new(),
            scenario: scenario.clone(),
            stats: Accumulator::new(
                scenario.controller.warmup,
                scenario.potential.lambda_min,
                scenario.rates.log_hz,
            ),
        };
        // Bounded (a few MB of samples): a writer that falls far behind then slows the
        // loop instead of growing memory without end.
        let (jobs, receiver) = mpsc::sync_channel(8192 / BATCH);
        let writer = std::thread::Builder::new()
            .name("recorder".to_owned())
            .spawn(move || {
                lower_this_threads_priority();
                files.run(receiver)
            })
            .map_err(RunDirError::io(dir))?;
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
            world_events_seen: 0,
            collisions_seen: 0,
            events_sent: 0,
            counted: vec![n; n],
            heard: vec![messages::boot_heard(n); n],
            holding: vec![false; n],
        };
        recorder.write_meta()?;
        Ok(recorder)
    }

    fn write_meta(&self) -> Result<(), RunDirError> {
        let path = self.dir.join(META_JSON);
        let text = serde_json::to_string_pretty(&self.meta).expect("meta serializes");
        std::fs::write(&path, text + "\n").map_err(RunDirError::io(&path))
    }

    /// One logged instant: the truth now against the estimates the agents broadcast last
    /// (`states` in any order, at most one per agent id) and their commands. Only copies
    /// the state; every figure is computed on the writer thread.
    pub fn log(
        &mut self,
        world: &World,
        states: &[AgentState],
        commands: &[Vec3],
    ) -> Result<(), RunDirError> {
        let n = world.n();
        let mut by_id = vec![None; n];
        for s in states.iter().filter(|s| s.id < n) {
            by_id[s.id] = Some(*s);
        }
        self.collect_events(world);
        let live = rundir::metrics::live_team(&self.events, n, world.time());
        self.note_team_counts(world.time(), &by_id, &live);
        self.note_holds(world.time(), &by_id, &live);
        let snapshot = Snapshot {
            time: world.time(),
            positions: world.positions(),
            references: world.references().to_vec(),
            velocities: world.velocities(),
            clearances: world.clearances(),
            states: by_id,
            commands: commands.to_vec(),
            live,
        };
        self.pending.push(snapshot);
        if self.pending.len() >= BATCH {
            let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH));
            self.send(Job::Samples(batch))?;
        }
        self.send_events()
    }

    /// A "holding position" or "hold released" event for each live agent whose broadcast
    /// changed its word on whether it gave up restoring rigidity.
    fn note_holds(&mut self, time: f64, by_id: &[Option<AgentState>], live: &[bool]) {
        for (agent, state) in by_id.iter().enumerate() {
            let Some(state) = state.filter(|s| s.joined && live[agent]) else {
                continue;
            };
            if state.holding == self.holding[agent] {
                continue;
            }
            self.holding[agent] = state.holding;
            let (kind, detail) = if state.holding {
                (
                    EventKind::HoldingPosition { agent },
                    format!(
                        "lambda7_hat {:.4}: rigidity not restored within controller.recovery_timeout; the team is taken to be unable to, holding position",
                        state.estimates.lambda7_hat
                    ),
                )
            } else {
                (
                    EventKind::HoldReleased { agent },
                    format!(
                        "lambda7_hat {:.4}: moving again",
                        state.estimates.lambda7_hat
                    ),
                )
            };
            self.events.push(Event { time, kind, detail });
        }
    }

    /// Whether a message carries fewer heartbeats than the team has robots, so that the
    /// agents' views of the team are to be pieced together from every tick's broadcasts
    /// ([`Recorder::merge_heartbeats`]), not the logged instants' alone.
    pub fn heartbeats_windowed(&self) -> bool {
        self.scenario.state_codec().heartbeat_cycle() > 1
    }

    /// Takes each agent's carried heartbeats of `states` (its latest broadcasts) into
    /// its view of the team.
    pub fn merge_heartbeats(&mut self, states: &[AgentState]) {
        for s in states {
            if let Some(view) = self.heard.get_mut(s.id) {
                // A select, not a conditional store: vector lanes, every tick at 48.
                for (seen, &sent) in view.iter_mut().zip(&s.heard) {
                    *seen = if sent.is_nan() { *seen } else { sent };
                }
            }
        }
    }

    /// A "team count" event for each live, joined agent whose membership count changed.
    fn note_team_counts(&mut self, time: f64, by_id: &[Option<AgentState>], live: &[bool]) {
        let n = by_id.len();
        let timeout = self.scenario.member_timeout_s();
        for (agent, state) in by_id.iter().enumerate() {
            // A silent agent's frozen broadcast says nothing of the team now.
            let Some(state) = state.filter(|s| {
                s.joined && live[agent] && time - s.heard[agent] <= messages::MEMBER_TIMEOUT_S
            }) else {
                continue;
            };
            self.merge_heartbeats(std::slice::from_ref(&state));
            let alive: Vec<usize> =
                messages::alive_in(&self.heard[agent], time, n, timeout).collect();
            let count = alive.len().max(1);
            if count != self.counted[agent] {
                self.counted[agent] = count;
                let ids: Vec<String> = alive.iter().map(usize::to_string).collect();
                self.events.push(Event {
                    time,
                    kind: EventKind::TeamCount { agent },
                    detail: format!(
                        "{count} alive: {}{}",
                        ids.join(" "),
                        if count < messages::MIN_RIGID_TEAM {
                            " (too few to be rigid; holding position)"
                        } else {
                            ""
                        }
                    ),
                });
            }
        }
    }

    /// Takes the world's events and collisions since the last call into `events`.
    fn collect_events(&mut self, world: &World) {
        let start = self.events.len();
        let collisions = &world.collisions()[self.collisions_seen..];
        self.events.extend(collisions.iter().map(|c| Event {
            time: c.time,
            kind: EventKind::Collision,
            detail: c.what.clone(),
        }));
        self.collisions_seen += collisions.len();
        let events = &world.events()[self.world_events_seen..];
        self.events.extend(events.iter().cloned());
        self.world_events_seen += events.len();
        self.events[start..].sort_by(|a, b| a.time.total_cmp(&b.time));
    }

    /// Hands the events not yet written to the writer thread.
    fn send_events(&mut self) -> Result<(), RunDirError> {
        if self.events_sent == self.events.len() {
            return Ok(());
        }
        let new = self.events[self.events_sent..].to_vec();
        self.events_sent = self.events.len();
        self.send(Job::Events(new))
    }

    /// Hands a job to the writer thread; if it stopped on an error, returns that error.
    fn send(&mut self, job: Job) -> Result<(), RunDirError> {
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

    fn join_writer(&mut self) -> Result<(), RunDirError> {
        self.jobs = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(result)) => {
                self.stats = Some(result?);
                Ok(())
            }
            Some(Err(_)) => Err(RunDirError::Io {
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

    /// Records an agent process that died: an event, and from now on the truth figures
    /// are those of the live team (its robot is still in `truth.csv` and counts in α).
    pub fn agent_died(&mut self, world: &World, agent: usize) -> Result<(), RunDirError> {
        let time = world.time();
        // The world's events up to now come first: the file stays in time order.
        self.collect_events(world);
        // A new process of it starts knowing nothing: its first count is news.
        if let Some(counted) = self.counted.get_mut(agent) {
            *counted = 0;
        }
        if let Some(heard) = self.heard.get_mut(agent) {
            *heard = [-1.0; messages::MAX_TEAM];
        }
        self.events.push(Event {
            time,
            kind: EventKind::AgentDied { agent },
            detail: "process died; its robot hovers".to_owned(),
        });
        self.send_events()
    }

    /// Records a new process of a dead agent joining the run: the truth figures count its
    /// robot again.
    pub fn agent_rejoined(&mut self, world: &World, agent: usize) -> Result<(), RunDirError> {
        self.collect_events(world);
        self.events.push(Event {
            time: world.time(),
            kind: EventKind::AgentRejoined { agent },
            detail: "a new process joined; it boots from its neighbours".to_owned(),
        });
        self.send_events()
    }

    /// Records an agent whose commands stalled (its robot held at hover) or resumed.
    pub fn commands_stalled(
        &mut self,
        world: &World,
        agent: usize,
        held: bool,
        missed_ticks: u64,
    ) -> Result<(), RunDirError> {
        self.collect_events(world);
        // The live team follows from the events ([`rundir::metrics::live_team`]).
        self.events.push(if held {
            Event {
                time: world.time(),
                kind: EventKind::CommandsStalled { agent },
                detail: format!("no command for {missed_ticks} ticks; its robot hovers"),
            }
        } else {
            Event {
                time: world.time(),
                kind: EventKind::CommandsResumed { agent },
                detail: String::new(),
            }
        });
        self.send_events()
    }

    /// Flushes every file, writes the last events, `summary.json` and the final
    /// `meta.json`; `messages` adds the multi-process runtime's message figures.
    pub fn finish(
        mut self,
        world: &World,
        wall_s: f64,
        exit: &ExitReason,
        messages: Option<MessageStats>,
    ) -> Result<Summary, RunDirError> {
        self.collect_events(world);
        let counts = RunCounts::from_events(
            &self.events,
            world.min_pair_distance(),
            (self.edges_min, self.edges_max),
        );
        let rest = std::mem::take(&mut self.pending);
        self.send(Job::Samples(rest))?;
        self.send_events()?;
        self.send(Job::Finish)?;
        self.join_writer()?;

        let figures = self
            .stats
            .take()
            .expect("the writer thread finished")
            .finish();
        let summary = Summary::new(
            &self.scenario,
            exit,
            figures,
            counts,
            world.time(),
            wall_s,
            messages,
        );
        let path = self.dir.join(SUMMARY_JSON);
        let text = serde_json::to_string_pretty(&summary).expect("summary serializes");
        std::fs::write(&path, text + "\n").map_err(RunDirError::io(&path))?;
        self.meta.end_utc = Some(meta::utc_iso());
        self.meta.exit_reason = Some(exit.describe());
        self.write_meta()?;
        Ok(summary)
    }
}
