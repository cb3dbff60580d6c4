use messages::{
    AgentOutput, AgentState, AgentStep, CHANNELS, Estimates, MAX_ANCHORS, Measurements, StepInputs,
    Vec3,
};
use rigidity::PotentialParams;
use rigidity::weights::WeightParams;
use scenario::{
    Consensus, Controller, EigenGains, EstimatorMode, PositionScaling, Scenario, Steering,
};
use smallvec::SmallVec;

use crate::anchors::AnchorChoice;
use crate::consensus::{channels, consensus_inputs, consensus_rates};
use crate::controller::{
    NORM_FLOOR, TeamSums, Trusted, broadcast_intent, collision_factor, command, controlled_level,
    edge_energy, edge_weight, eigenvalue_gradient, intent, lambda7_gradient,
};
use crate::eigen::{
    Averages, EigenRate, eigenvector_rate, eigenvector8_rate, gram_factor, u2_bar, v2_bar,
};
use crate::link_filter::{LinkFilter, sanitize};
use crate::membership::{JoinStep, Joiner, merge_heard_into};
use crate::neighbours::{Neighbour, Neighbours, fill_sensed_neighbours};
use crate::position::{position_correction, position_increment};
use crate::reading::{
    Quotient, certificate_inputs, kato_temple_estimate, lambda7_bound, lower_first, quotient,
    readings,
};
use crate::trust::Trust;

mod config;
pub use config::*;

/// One robot's estimator-controller pipeline.
#[derive(Debug, Clone)]
pub struct Agent {
    config: AgentConfig,
    state: AgentState,
    anchors: AnchorChoice,
    links: LinkFilter,
    /// Set by [`Agent::join_in_flight`]: the next steps boot the estimates from the
    /// neighbours ([`crate::membership`]) before anything else.
    joining: Option<Joiner>,
    /// The robots counted alive at the last step, and until when the agent hovers since
    /// that count last changed (`controller.settle_time`).
    counted: usize,
    hold_until: f64,
    /// Since when λ̂7 has stayed at or below λmin (after the warm-up, since the team last
    /// changed): past `controller.recovery_timeout` the agent holds position.
    low_since: Option<f64>,
    /// The heavy-ball momenta of the two eigenvector estimators (`estimator.projected.
    /// momentum`): internal, not broadcast.
    momentum: [Vec3; 2],
    /// The position estimator's heavy-ball momentum (`estimator.position_momentum`):
    /// internal, not broadcast.
    position_momentum: Vec3,
    /// v̂'s estimate of λ7 at the last step ([`published`]).
    estimate7: f64,
    /// That estimate's rate, low-passed over the consensus lag: how far λ7 moved while the
    /// certificate's averages caught up ([`certificate_lag`]).
    lambda7_rate: f64,
    /// Whether the warm-up has ended, and the certificate the barrier acts on.
    trust: Trust,
}

/// How long the certificate's consensus averages lag the team's sums, s: twice the
/// consensus's `1/γ` (its disagreement modes are slower than its forgetting). The lag of
/// the eigenvector estimate itself is in the residual; this is what the residual, read
/// through the consensus, has not seen yet.
fn certificate_lag(cfg: &AgentConfig) -> f64 {
    2.0 / cfg.consensus.gamma
}

impl Agent {
    /// A fresh agent with an initial guess of its position in the common frame and an
    /// initial eigenvector estimate (random, so that it is not orthogonal to v).
    pub fn new(
        config: AgentConfig,
        position_guess: Vec3,
        eigenvector_guess: Vec3,
        eigenvector8_guess: Vec3,
    ) -> Self {
        let z = consensus_inputs(
            &position_guess,
            &eigenvector_guess,
            0.0,
            0.0,
            &eigenvector8_guess,
            &Vec3::zeros(),
            config.steered,
        );
        let mut state = AgentState {
            position: position_guess,
            eigenvector: eigenvector_guess,
            eigenvector8: eigenvector8_guess,
            estimates: Estimates {
                consensus_z: z,
                ..Estimates::BOOT
            },
            ..AgentState::blank(config.id, config.n)
        };
        let estimate7;
        (
            [state.estimates.lambda7_hat, state.estimates.lambda8_hat],
            estimate7,
        ) = published_from(&config, &state.estimates.consensus_z);
        let counted = config.n;
        Self {
            links: LinkFilter::new(config.n, config.range_gate, config.link_hold),
            config,
            state,
            anchors: AnchorChoice::default(),
            joining: None,
            counted,
            hold_until: f64::NEG_INFINITY,
            low_since: None,
            momentum: [Vec3::zeros(); 2],
            position_momentum: Vec3::zeros(),
            estimate7,
            lambda7_rate: 0.0,
            trust: Trust::new(),
        }
    }

    /// This agent (re)starts in a run already under way: instead of its boot guesses it
    /// takes its estimates from its neighbours at its first steps, and until it can
    /// (fewer than [`crate::MIN_BOOT_NEIGHBOURS`] neighbours in reach) it commands hover
    /// and broadcasts `joined = false`.
    pub fn join_in_flight(&mut self) {
        self.joining = Some(Joiner::default());
        self.state.joined = false;
        self.state.heard = [-1.0; messages::MAX_TEAM];
    }

    /// Whether this agent is still waiting to boot from its neighbours.
    pub fn is_joining(&self) -> bool {
        self.joining.is_some()
    }

    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The state to broadcast (before the first step: the initial one).
    pub fn state(&self) -> &AgentState {
        &self.state
    }

    /// One tick: uses this agent's measurements and the states its neighbours broadcast at
    /// the previous tick (any list; only sensed partners are read). Every filter reads the
    /// state of the previous tick and is integrated by one explicit Euler step of `dt`;
    /// returns the command to apply and the state to broadcast.
    pub fn step(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
    ) -> AgentOutput {
        let command = self.step_command(dt, measurements, broadcasts);
        AgentOutput {
            command,
            state: self.state,
        }
    }

    /// [`Agent::step`] returning the command alone: the state to broadcast is then
    /// [`Agent::state`], for a runtime that reads it in place (a state is a kilobyte).
    pub fn step_command(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
    ) -> Vec3 {
        self.step_inner(dt, measurements, broadcasts, Checked::No)
    }

    /// [`Agent::step_command`] on broadcasts the runtime has already found [`usable`]
    /// (every number finite): a runtime that hands one list to all its agents checks each
    /// state once per tick, not once per agent that senses it.
    pub fn step_command_on_usable(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        usable_broadcasts: &[AgentState],
    ) -> Vec3 {
        debug_assert!(usable_broadcasts.iter().all(usable));
        self.step_inner(dt, measurements, usable_broadcasts, Checked::Usable)
    }

    fn step_inner(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
        checked: Checked,
    ) -> Vec3 {
        let clean = sanitize(measurements, self.config.id, self.config.n);
        // Out of `self` while its output is read: the filtered measurements are the link
        // filter's own buffer (no copy per tick).
        let mut links = std::mem::take(&mut self.links);
        let filtered = links.apply(&clean, dt, &self.config.weights);
        let command = self.step_filtered(dt, &clean, filtered, broadcasts, checked);
        self.links = links;
        command
    }

    /// The step on this tick's measurements, `clean` (sanitized) and `measurements` (the
    /// link filter's output).
    fn step_filtered(
        &mut self,
        dt: f64,
        clean: &Measurements,
        measurements: &Measurements,
        broadcasts: &[AgentState],
        checked: Checked,
    ) -> Vec3 {
        let sensed = sensed_broadcasts(
            (self.config.id, self.config.n),
            [clean, measurements],
            broadcasts,
            checked,
        );
        let broadcasts = sensed.as_slice();
        if let Some(command) = self.join_step(clean, measurements, broadcasts) {
            return command;
        }
        let cfg = &self.config;
        let mut neighbours = Neighbours::new();
        fill_sensed_neighbours(
            &mut neighbours,
            cfg.id,
            &self.state,
            &cfg.weights,
            measurements,
            broadcasts,
        );
        // Merged into the state to broadcast at once: no filter of this step reads the
        // heartbeats of the previous one.
        merge_heard_into(
            &mut self.state.heard,
            (cfg.id, cfg.n),
            measurements.time,
            neighbours.iter().map(|nb| &nb.state.heard),
        );
        // The team size of every normalisation: the robots this agent knows alive.
        let n_live = messages::alive_in(
            &self.state.heard,
            measurements.time,
            cfg.n,
            cfg.member_timeout,
        )
        .count()
        .max(1);
        let estimates = &self.state.estimates;
        self.trust.observe(
            cfg,
            measurements.time,
            dt,
            estimates.lambda7_bound,
            readings(&cfg.gains, &estimates.consensus_z),
        );
        let (holding, gave_up) = self.holding(n_live, measurements.time);
        let rates = self.rates(n_live, holding, measurements, &neighbours);
        let anchors = if self.config.is_special() {
            self.anchors.choose(measurements)
        } else {
            [None; MAX_ANCHORS]
        };
        self.integrate(dt, measurements.tick, &rates);
        let next = &mut self.state;
        next.holding = gave_up;
        next.anchors = anchors;
        rates.command
    }

    /// While the agent is joining a running team: boots it once its join succeeds
    /// (`None`: go on with the step), or the command of this tick meanwhile.
    fn join_step(
        &mut self,
        clean: &Measurements,
        measurements: &Measurements,
        broadcasts: &[&AgentState],
    ) -> Option<Vec3> {
        let joiner = self.joining.as_mut()?;
        // The filtered links need two agreeing ranges: a joining agent boots on the
        // clean ones of this tick.
        match joiner.step(self.config.id, clean, broadcasts) {
            JoinStep::Booted(boot) => {
                let state = &mut self.state;
                state.position = boot.position;
                state.eigenvector = boot.eigenvector;
                state.eigenvector8 = boot.eigenvector8;
                state.estimates.consensus_z = boot.consensus_z;
                state.estimates.consensus_w = [0.0; CHANNELS];
                state.heard = boot.heard;
                state.joined = true;
                (
                    [state.estimates.lambda7_hat, state.estimates.lambda8_hat],
                    self.estimate7,
                ) = published_from(&self.config, &state.estimates.consensus_z);
                self.joining = None;
                self.counted =
                    state.live_count(measurements.time, self.config.n, self.config.member_timeout);
                self.hold_until = measurements.time + self.config.controller.settle_time;
                self.low_since = None;
                self.momentum = [Vec3::zeros(); 2];
                self.position_momentum = Vec3::zeros();
                None
            }
            step @ (JoinStep::Wait | JoinStep::Probe(_)) => {
                self.state.tick = measurements.tick;
                Some(match step {
                    JoinStep::Probe(velocity) => velocity,
                    _ => Vec3::zeros(),
                })
            }
        }
    }

    /// Whether the robot holds still this tick (a new team settling, too few to be rigid,
    /// or a recovery given up), and whether it gave up.
    fn holding(&mut self, n_live: usize, time: f64) -> (bool, bool) {
        let cfg = &self.config;
        if n_live != self.counted {
            self.counted = n_live;
            self.hold_until = time + cfg.controller.settle_time;
            // A new team: a new attempt at restoring rigidity.
            self.low_since = None;
        }
        // A team that did not restore rigidity within the timeout is taken to be unable to:
        // it holds position rather than chase a gradient that leads nowhere, until λ̂7 is
        // above λmin again or the team changes.
        if self.state.estimates.lambda7_hat > cfg.potential.lambda_min || !self.trust.warmed_up() {
            self.low_since = None;
        } else {
            self.low_since.get_or_insert(time);
        }
        let gave_up = cfg.controller.recovery_timeout > 0.0
            && self
                .low_since
                .is_some_and(|since| time - since >= cfg.controller.recovery_timeout);
        // Too few to be rigid: no motion can restore rigidity, so none is commanded.
        let holding = time < self.hold_until || n_live < messages::MIN_RIGID_TEAM || gave_up;
        (holding, gave_up)
    }

    /// Every rate of this step, and the command, from the state before it.
    fn rates(
        &self,
        n_live: usize,
        holding: bool,
        measurements: &Measurements,
        neighbours: &[Neighbour],
    ) -> StepRates {
        let cfg = &self.config;
        let own = &self.state;
        let (c_i, grad_c_i) = collision_factor(&cfg.weights, neighbours, measurements);
        // Extended in place: a collected list would be moved into the frame by a copy.
        let mut weights: SmallVec<[(f64, Vec3); 16]> = SmallVec::new();
        weights.extend(
            neighbours
                .iter()
                .map(|nb| edge_weight(&cfg.weights, nb, c_i, &grad_c_i)),
        );
        let z = &own.estimates.consensus_z;
        let [reading7, reading8] = readings(&cfg.gains, z);
        let averages = Averages {
            z,
            gram: gram_factor(cfg.mode, z),
        };
        let v_rate = eigenvector_rate(
            cfg,
            n_live,
            &own.position,
            &own.eigenvector,
            &averages,
            neighbours,
            &weights,
        );
        let gradient7 = lambda7_gradient(n_live, &own.eigenvector, v2_bar(z), neighbours, &weights);
        let lambda8 = (3.0 * n_live as f64 * u2_bar(z) > NORM_FLOOR).then(|| {
            let gradient8 = eigenvalue_gradient(
                n_live,
                &own.eigenvector8,
                u2_bar(z),
                neighbours,
                &weights,
                |s| (s.eigenvector8, s.estimates.edge_energy[1]),
            );
            (reading8, gradient8)
        });
        // Each eigenvalue with its own estimator's gradient: the readings, not their order.
        let (level, gradient) = controlled_level(cfg, (reading7, gradient7), lambda8);
        let team = TeamSums::from_consensus(n_live, z);
        let intent = intent(cfg, z, measurements);
        let command = if holding || !self.trust.warmed_up() {
            Vec3::zeros()
        } else {
            // Never more trusted than the certificate allows.
            let trusted = Trusted {
                level,
                distrust: self.trust.excess(cfg),
            };
            command(
                cfg,
                trusted,
                &gradient,
                &team,
                measurements,
                neighbours,
                &intent,
            )
        };
        let u_rate = eigenvector8_rate(
            cfg,
            n_live,
            &own.position,
            (&own.eigenvector, &own.eigenvector8),
            &averages,
            neighbours,
            &weights,
        );
        let position = position_correction(cfg, &own.position, neighbours);
        let (dz, dw) = consensus_rates(
            cfg,
            own,
            &gradient,
            &broadcast_intent(cfg, measurements),
            &intent,
            certificate_inputs(&averages, &own.eigenvector, &v_rate, reading7),
            neighbours,
            &weights,
        );
        StepRates {
            command,
            position,
            eigenvector: v_rate,
            eigenvector8: u_rate,
            consensus: (dz, dw),
            collision_factor: c_i,
            energy: edge_energy(&own.eigenvector, &own.eigenvector8, neighbours, &weights),
        }
    }

    /// One explicit step of `dt` of every estimate, and what the state derives from them.
    fn integrate(&mut self, dt: f64, tick: u64, rates: &StepRates) {
        let cfg = &self.config;
        // In place: the state is a kilobyte, and a step is a few of them.
        let next = &mut self.state;
        next.tick = tick;
        next.position += position_increment(
            cfg.position_momentum,
            dt,
            &rates.position,
            &rates.command,
            &mut self.position_momentum,
        );
        let [momentum7, momentum8] = &mut self.momentum;
        next.eigenvector += rates.eigenvector.increment(&cfg.gains, dt, momentum7);
        next.eigenvector8 += rates.eigenvector8.increment(&cfg.gains, dt, momentum8);
        let (dz, dw) = &rates.consensus;
        for k in 0..channels(cfg.mode) {
            next.estimates.consensus_z[k] += dt * dz[k];
            next.estimates.consensus_w[k] += dt * dw[k];
        }
        let z = &next.estimates.consensus_z;
        // Read once: the estimate and its certificate are built on the same quotient.
        let read = quotient(z, gram_factor(cfg.mode, z).as_ref());
        let readings = readings(&cfg.gains, z);
        let previous = self.estimate7;
        (
            [next.estimates.lambda7_hat, next.estimates.lambda8_hat],
            self.estimate7,
        ) = published(cfg, readings, read.as_ref());
        // v̂'s estimate's rate, low-passed over the consensus lag (the certificate's lag term).
        let rate = (self.estimate7 - previous) / dt;
        let lag = certificate_lag(cfg);
        if rate.is_finite() {
            self.lambda7_rate += (dt / (lag + dt)) * (rate - self.lambda7_rate);
        }
        // The certificate bounds v̂'s estimate's error; where û's reading is the lower, λ̂7
        // lies that far under v̂'s, and the bound widens by the step (triangle inequality).
        next.estimates.lambda7_bound = lambda7_bound(
            z,
            read.as_ref(),
            [self.estimate7, readings[1]],
            self.lambda7_rate.abs() * lag,
            cfg.wire_rounding,
        ) + (self.estimate7 - next.estimates.lambda7_hat).max(0.0);
        next.estimates.collision_factor = rates.collision_factor;
        next.estimates.edge_energy = rates.energy;
    }
}

/// `([λ̂7, λ̂8], v̂'s estimate of λ7)`: what an agent publishes from its estimators'
/// `readings` and v̂'s Rayleigh quotient. In the projected form v̂'s estimate is its
/// reading, refined by the quotient's interval on the ideal channel ([`Lambda7Reading`],
/// [`kato_temple_estimate`]), and the lower of it and û's reading comes first
/// ([`lower_first`]); in the paper's form the readings as they are.
fn published(
    cfg: &AgentConfig,
    readings: [f64; 2],
    quotient: Option<&Quotient>,
) -> ([f64; 2], f64) {
    match cfg.mode {
        EstimatorMode::Projected => {
            let estimate7 = match cfg.reading {
                Lambda7Reading::Interval => {
                    kato_temple_estimate(quotient, readings, cfg.wire_rounding)
                }
                Lambda7Reading::Normalisation => readings[0],
            };
            (lower_first([estimate7, readings[1]]), estimate7)
        }
        _ => (readings, readings[0]),
    }
}

/// [`published`] from the averages `z` alone: a boot state's.
fn published_from(cfg: &AgentConfig, z: &[f64; CHANNELS]) -> ([f64; 2], f64) {
    published(
        cfg,
        readings(&cfg.gains, z),
        quotient(z, gram_factor(cfg.mode, z).as_ref()).as_ref(),
    )
}

/// What one step computes before it integrates.
struct StepRates {
    command: Vec3,
    position: Vec3,
    eigenvector: EigenRate,
    eigenvector8: EigenRate,
    consensus: ([f64; CHANNELS], [f64; CHANNELS]),
    collision_factor: f64,
    energy: [f64; 2],
}

/// The broadcasts of the partners this step senses: only those are read, so that the
/// step costs the degree, not the team size (a runtime may hand every agent's state); one
/// that is not finite, not of this team or not yet joined is not used.
fn sensed_broadcasts<'a>(
    (id, n): (usize, usize),
    measured: [&Measurements; 2],
    broadcasts: &'a [AgentState],
    checked: Checked,
) -> SmallVec<[&'a AgentState; 16]> {
    let mut sensed = [false; messages::MAX_TEAM];
    for link in measured.iter().flat_map(|m| &m.links) {
        sensed[link.partner] = link.partner != id;
    }
    let mut out: SmallVec<[&AgentState; 16]> = SmallVec::new();
    out.extend(broadcasts.iter().filter(|s| {
        s.id < n && sensed[s.id] && s.joined && (checked == Checked::Usable || usable(s))
    }));
    out
}

impl AgentStep for Agent {
    fn state(&self) -> &AgentState {
        Agent::state(self)
    }

    fn step(&mut self, inputs: StepInputs<'_>) -> AgentOutput {
        Agent::step(self, inputs.dt, inputs.measurements, inputs.broadcasts)
    }

    fn join_in_flight(&mut self) {
        Agent::join_in_flight(self)
    }
}

/// Whether the runtime checked the broadcasts it hands a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Checked {
    No,
    Usable,
}

/// Whether every number of a neighbour's broadcast that the step reads is finite.
pub fn usable(s: &AgentState) -> bool {
    s.is_finite()
        & s.estimates.collision_factor.is_finite()
        & messages::all_finite(&s.estimates.edge_energy)
        & messages::all_finite(&s.estimates.consensus_z)
        & messages::all_finite(&s.estimates.consensus_w)
        && s.anchors
            .iter()
            .flatten()
            .all(|(_, m)| messages::all_finite(m.as_slice()))
}

#[cfg(test)]
mod crossing_tests;
