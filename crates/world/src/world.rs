use messages::{LinkMeasurement, Measurements};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rigidity::Vec3;
use std::cell::RefCell;

use rigidity::weights::{Clearances, PairWeight, PointClearance, pair_weights_from};
use scenario::{Operator, Scenario};

use crate::broad_phase::PairDistances;
use crate::quadrotor::{max_tilt_tan, rk4_step_with_tilt};
use crate::{ObstacleMap, QuadrotorState, hover_state};
use messages::events::{Event, EventKind, LinkLoss};

/// Index of pair `u < v` in the lexicographic list of the complete graph on `n` agents.
pub fn pair_index(u: usize, v: usize, n: usize) -> usize {
    debug_assert!(u < v && v < n);
    u * (2 * n - u - 1) / 2 + (v - u - 1)
}

/// Operator input below this speed counts as "off", m/s.
const OPERATOR_ON_SPEED: f64 = 1e-3;

/// A collision event: the first tick of a contact.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    pub time: f64,
    /// `"robots 2-4"`, `"robot 3 - obstacle"`, `"robot 3 - floor"`, `"robot 3 - bounds"`.
    pub what: String,
}

/// Seed offset of the world's noise stream, so that it differs from the agents' streams
/// drawn from the same scenario seed.
const WORLD_STREAM: u64 = 0x05EE_D0F0_A11D;

/// Seed offset of the sensing faults (dropouts, outliers): a stream of its own, so that
/// turning faults on leaves the range noise of every other link as it was.
const FAULT_STREAM: u64 = 0x0FA0_17ED_5EED;

/// Operator inputs from outside the scenario (a person at a stick, through `--ros2`): an
/// operated robot's `Some(velocity)` replaces its scripted input, bounded by the
/// operator's `max_speed` like the script's.
pub trait OperatorInputs: Send + Sync {
    fn input(&self, agent: usize) -> Option<[f64; 3]>;
}

pub struct World {
    scenario: Scenario,
    obstacles: ObstacleMap,
    references: Vec<Vec3>,
    robots: Vec<QuadrotorState>,
    rng: StdRng,
    fault_rng: StdRng,
    /// `sensing.latency` in agent ticks, and the measurements not yet delivered.
    latency_ticks: usize,
    delayed: std::collections::VecDeque<Vec<Measurements>>,
    tick: u64,
    time: f64,
    dt: f64,
    substeps: usize,
    sensed: Vec<bool>,
    sensed_initialised: bool,
    edge_losses: u64,
    edge_gains: u64,
    in_contact: Vec<bool>,
    collisions: Vec<Collision>,
    min_pair_distance: f64,
    /// The obstacle clearances at the current positions, for the tick they belong to:
    /// sensing and recorders share one set of queries per tick.
    clearances: RefCell<Option<(u64, Clearances)>>,
    /// Each robot's blended obstacle clearance at its current position, from the contact
    /// check's closest-point queries (the positions only change in [`World::step`]).
    point_clearances: Vec<Option<PointClearance>>,
    /// A used tick's measurements, handed back to be refilled ([`World::recycle`]).
    spare: Vec<Measurements>,
    /// The robots' positions, kept with them (sensing and contacts read them every tick).
    positions: Vec<Vec3>,
    /// The robot pairs' distances at the current positions, within the sensing range (or
    /// contact distance) along x: contacts and sensing share them.
    pairs: PairDistances,
    events: Vec<Event>,
    operator_on: Vec<bool>,
    external_operators: Option<std::sync::Arc<dyn OperatorInputs>>,
    /// Which of the scenario's scripted faults are in effect.
    fault_on: Vec<bool>,
}

impl World {
    /// The world of a validated scenario, robots hovering at their start positions.
    pub fn new(scenario: &Scenario) -> Self {
        let n = scenario.n();
        let start = scenario.start_positions();
        let substeps = (scenario.rates.physics_hz / scenario.rates.agent_hz).round() as usize;
        let mut world = Self {
            obstacles: ObstacleMap::new(&scenario.world, scenario.weights.obstacle_reach()),
            references: start.clone(),
            robots: start.iter().map(|&p| hover_state(p)).collect(),
            positions: start.clone(),
            spare: Vec::new(),
            rng: StdRng::seed_from_u64(scenario.seed ^ WORLD_STREAM),
            fault_rng: StdRng::seed_from_u64(scenario.seed ^ FAULT_STREAM),
            latency_ticks: (scenario.sensing.latency * scenario.rates.agent_hz).round() as usize,
            delayed: std::collections::VecDeque::new(),
            tick: 0,
            time: 0.0,
            dt: 1.0 / scenario.rates.agent_hz,
            substeps,
            sensed: vec![false; n * (n - 1) / 2],
            sensed_initialised: false,
            edge_losses: 0,
            edge_gains: 0,
            in_contact: vec![false; n * (n - 1) / 2 + 4 * n],
            collisions: Vec::new(),
            min_pair_distance: f64::INFINITY,
            clearances: RefCell::new(None),
            point_clearances: Vec::new(),
            pairs: PairDistances::default(),
            events: Vec::new(),
            operator_on: vec![false; scenario.operators.len()],
            external_operators: None,
            fault_on: vec![false; scenario.faults.len()],
            scenario: scenario.clone(),
        };
        world.check_contacts();
        world
    }

    pub fn obstacles(&self) -> &ObstacleMap {
        &self.obstacles
    }

    pub fn n(&self) -> usize {
        self.robots.len()
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    /// Real quadrotor positions.
    pub fn positions(&self) -> Vec<Vec3> {
        self.positions.clone()
    }

    pub fn velocities(&self) -> Vec<Vec3> {
        self.robots.iter().map(|r| r.velocity).collect()
    }

    /// Reference points `p_i` the quadrotors track.
    pub fn references(&self) -> &[Vec3] {
        &self.references
    }

    pub fn edge_losses(&self) -> u64 {
        self.edge_losses
    }

    pub fn edge_gains(&self) -> u64 {
        self.edge_gains
    }

    /// Sensed links of the last [`World::sense`], per pair in lexicographic order.
    pub fn sensed(&self) -> &[bool] {
        &self.sensed
    }

    pub fn collisions(&self) -> &[Collision] {
        &self.collisions
    }

    /// Every robot's and every in-range pair's obstacle clearance now (cached per tick).
    pub fn clearances(&self) -> Clearances {
        self.with_clearances(Clearances::clone)
    }

    /// `f` of the clearances now, queried once per tick and then borrowed from the cache.
    fn with_clearances<T>(&self, f: impl FnOnce(&Clearances) -> T) -> T {
        let mut cache = self.clearances.borrow_mut();
        if !matches!(&*cache, Some((tick, _)) if *tick == self.tick) {
            *cache = Some((self.tick, self.query_clearances()));
        }
        f(&cache.as_ref().expect("filled above").1)
    }

    /// The clearances now, moved out of the cache (queried if it holds another tick's).
    fn take_clearances(&mut self) -> Clearances {
        match self.clearances.get_mut().take() {
            Some((tick, c)) if tick == self.tick => c,
            _ => self.query_clearances(),
        }
    }

    fn query_clearances(&self) -> Clearances {
        Clearances {
            point: self.point_clearances.clone(),
            segment: Clearances::segments_from(
                &self.scenario.weights,
                &self.positions,
                self.pairs.as_slice(),
                &self.obstacles,
            ),
        }
    }

    /// The true weights `W_uv` and their factors now (no gradients): what recorders log.
    pub fn truth_weights(&self) -> Vec<PairWeight> {
        self.with_clearances(|c| {
            pair_weights_from(&self.scenario.weights, &self.positions, c, false)
        })
    }

    /// Edge and operator events so far (collisions: [`World::collisions`]).
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    pub fn min_pair_distance(&self) -> f64 {
        self.min_pair_distance
    }

    /// What every robot senses now, from the real positions: range (noisy) for every
    /// pair within range D with line-of-sight clearance > ℓ_min, the clearance and its
    /// gradient, the robot's own obstacle clearance, the special agent's relative
    /// positions (noisy range and bearing), and the operators' inputs.
    pub fn sense(&mut self) -> Vec<Measurements> {
        let n = self.n();
        let params = self.scenario.weights;
        let sensing = self.scenario.sensing;
        let special = self.scenario.agents.special;
        // Out of the cache for this tick's use (and back below): no copy.
        let clearances = self.take_clearances();
        let positions = std::mem::take(&mut self.positions);
        self.mark_faults();
        // Into the lists of a tick handed back by `recycle`, when there is one: no
        // allocation per robot and tick.
        let mut out = std::mem::take(&mut self.spare);
        out.resize_with(n, Measurements::default);
        for (m, point) in out.iter_mut().zip(&clearances.point) {
            m.tick = self.tick;
            m.time = self.time;
            m.links.clear();
            m.links.reserve(n - 1);
            m.obstacle_clearance = point.map(|c| (c.distance, c.gradient));
            m.relative_positions.clear();
            m.operator_input = Vec3::zeros();
        }
        for u in 0..n {
            for v in u + 1..n {
                let k = pair_index(u, v, n);
                // Infinite for a pair the sweep left out: beyond the range, not sensed.
                let distance = self.pairs.get(k);
                let los = clearances.segment[k];
                let sensed = params.link_sensed(distance, los.map(|c| c.distance));
                if self.sensed_initialised && sensed != self.sensed[k] {
                    self.note_link_change(u, v, sensed, distance >= params.sensing_range);
                }
                self.sensed[k] = sensed;
                if !sensed {
                    continue;
                }
                let Some(range) = self.measure_range(u, v, distance) else {
                    continue;
                };
                let (clearance, grad_u, grad_v) = match los {
                    Some(c) => (Some(c.distance), c.gradient_a, c.gradient_b),
                    None => (None, Vec3::zeros(), Vec3::zeros()),
                };
                out[u].links.push(LinkMeasurement {
                    partner: v,
                    range,
                    los_clearance: clearance,
                    los_gradient: grad_u,
                });
                out[v].links.push(LinkMeasurement {
                    partner: u,
                    range,
                    los_clearance: clearance,
                    los_gradient: grad_v,
                });
                if u == special || v == special {
                    let (from, to) = if u == special { (u, v) } else { (v, u) };
                    let relative = self.bearing_measurement(
                        positions[to] - positions[from],
                        range,
                        sensing.bearing_noise,
                    );
                    out[special].relative_positions.push((to, relative));
                }
            }
        }
        self.sensed_initialised = true;
        *self.clearances.get_mut() = Some((self.tick, clearances));
        for m in &mut out {
            m.links.sort_by_key(|l| l.partner);
        }
        out[special].relative_positions.sort_by_key(|r| r.0);
        self.operator_inputs(&mut out, &positions);
        self.positions = positions;
        self.delay(out)
    }

    /// An edge gained or lost since the last tick: counted, and an event.
    fn note_link_change(&mut self, u: usize, v: usize, sensed: bool, out_of_range: bool) {
        if sensed {
            self.edge_gains += 1
        } else {
            self.edge_losses += 1
        }
        let kind = if sensed {
            EventKind::EdgeGained { u, v }
        } else if out_of_range {
            EventKind::EdgeLost {
                u,
                v,
                cause: LinkLoss::Range,
            }
        } else {
            EventKind::EdgeLost {
                u,
                v,
                cause: LinkLoss::Occlusion,
            }
        };
        self.events.push(Event {
            time: self.time,
            kind,
            detail: match kind {
                EventKind::EdgeLost { cause, .. } => cause.as_str().to_owned(),
                _ => String::new(),
            },
        });
    }

    /// The range both ends of a sensed link measure this tick (noise, an outlier), or
    /// `None` when the scripted faults or a dropout leave it out.
    fn measure_range(&mut self, u: usize, v: usize, distance: f64) -> Option<f64> {
        let sensing = self.scenario.sensing;
        if self.link_dropped(u, v) {
            return None;
        }
        // A failed exchange: this tick's measurement of the link is missing at both
        // ends (the link is still there; no event).
        if sensing.dropout > 0.0 && self.fault_rng.random::<f64>() < sensing.dropout {
            return None;
        }
        let mut range = distance + sensing.range_noise * self.normal();
        if sensing.outliers.rate > 0.0 && self.fault_rng.random::<f64>() < sensing.outliers.rate {
            range += sensing.outliers.size;
        }
        Some(range.max(1e-3))
    }

    /// Operators' inputs from outside the scenario from now on (realtime runs only: they
    /// follow the wall clock, not the run's).
    pub fn set_operator_inputs(&mut self, inputs: std::sync::Arc<dyn OperatorInputs>) {
        self.external_operators = Some(inputs);
    }

    /// Each operator's input into its robot's measurements, with an event when one starts
    /// or stops steering.
    fn operator_inputs(&mut self, out: &mut [Measurements], positions: &[Vec3]) {
        for (k, op) in self.scenario.operators.iter().enumerate() {
            let external = self
                .external_operators
                .as_ref()
                .and_then(|e| e.input(op.agent))
                .map(|[x, y, z]| within_max_speed(op, Vec3::new(x, y, z)));
            let input =
                external.unwrap_or_else(|| operator_input(op, self.time, &positions[op.agent]));
            let on = input.norm() > OPERATOR_ON_SPEED;
            if on != self.operator_on[k] {
                self.operator_on[k] = on;
                let agent = op.agent;
                self.events.push(Event {
                    time: self.time,
                    kind: if on {
                        EventKind::OperatorOn { agent }
                    } else {
                        EventKind::OperatorOff { agent }
                    },
                    detail: String::new(),
                });
            }
            out[op.agent].operator_input = input;
        }
    }

    /// `fault on` / `fault off` events as scripted faults begin and end (whoever carries
    /// them out: the world drops links, the team stalls and kills agents).
    fn mark_faults(&mut self) {
        for (index, fault) in self.scenario.faults.iter().enumerate() {
            let on = fault.active(self.time);
            if on != self.fault_on[index] {
                self.fault_on[index] = on;
                self.events.push(Event {
                    time: self.time,
                    kind: if on {
                        EventKind::FaultOn { index }
                    } else {
                        EventKind::FaultOff { index }
                    },
                    detail: fault.describe(),
                });
            }
        }
    }

    /// Whether a scripted `drop_link` fault holds the link's measurements back now.
    fn link_dropped(&self, u: usize, v: usize) -> bool {
        self.scenario
            .faults
            .iter()
            .zip(&self.fault_on)
            .any(|(f, &on)| {
                on && matches!(*f, scenario::Fault::DropLink { link, .. }
                if (link[0] == u && link[1] == v) || (link[0] == v && link[1] == u))
            })
    }

    /// Gives back a tick's measurements once they are used: the next [`World::sense`]
    /// refills their lists.
    pub fn recycle(&mut self, measurements: Vec<Measurements>) {
        self.spare = measurements;
    }

    /// `sensing.latency`: the measurements of `latency_ticks` ago (the oldest there is
    /// while the first ones are on their way), stamped with this tick and carrying this
    /// tick's operator inputs.
    fn delay(&mut self, now: Vec<Measurements>) -> Vec<Measurements> {
        if self.latency_ticks == 0 {
            return now;
        }
        self.delayed.push_back(now.clone());
        let mut old = if self.delayed.len() > self.latency_ticks {
            self.delayed.pop_front().expect("not empty")
        } else {
            self.delayed.front().expect("not empty").clone()
        };
        for (o, n) in old.iter_mut().zip(&now) {
            o.tick = n.tick;
            o.time = n.time;
            o.operator_input = n.operator_input;
        }
        old
    }

    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// `range` along the true direction turned by Gaussian bearing noise.
    fn bearing_measurement(&mut self, true_offset: Vec3, range: f64, bearing_noise: f64) -> Vec3 {
        let unit = true_offset.normalize();
        if bearing_noise == 0.0 {
            return range * unit;
        }
        let noise = Vec3::new(self.normal(), self.normal(), self.normal()) * bearing_noise;
        let perpendicular = noise - unit * unit.dot(&noise);
        range * (unit + perpendicular).normalize()
    }

    /// Applies one velocity command per robot for one agent period: the reference points
    /// integrate it (eq. 3) and the quadrotors track them, RK4 at the physics rate.
    pub fn step(&mut self, commands: &[Vec3]) {
        assert_eq!(commands.len(), self.n());
        let h = self.dt / self.substeps as f64;
        let model = self.scenario.quadrotor;
        let model = (&model, max_tilt_tan(&model));
        for ((robot, reference), command) in self
            .robots
            .iter_mut()
            .zip(&mut self.references)
            .zip(commands)
        {
            for _ in 0..self.substeps {
                *robot = rk4_step_with_tilt(model, robot, reference, command, h);
                *reference += h * command;
            }
        }
        for (position, robot) in self.positions.iter_mut().zip(&self.robots) {
            *position = robot.position;
        }
        self.tick += 1;
        self.time = self.tick as f64 * self.dt;
        self.check_contacts();
    }

    /// Updates the contact state from the real positions, records each new contact, and
    /// keeps each robot's obstacle clearance for the next [`World::sense`] (same positions).
    fn check_contacts(&mut self) {
        let n = self.n();
        let radius = self.scenario.world.robot_radius;
        let pairs = n * (n - 1) / 2;
        let cutoff = self.scenario.weights.sensing_range.max(2.0 * radius);
        self.pairs.update(&self.positions, cutoff);
        let nearest = if self.pairs.nearest().is_finite() {
            self.pairs.nearest()
        } else {
            // No pair within the cutoff (a scattered team): the summary's closest approach
            // is still the true one.
            rigidity::min_pair_distance(&self.positions)
        };
        self.min_pair_distance = self.min_pair_distance.min(nearest);
        for u in 0..n {
            for v in u + 1..n {
                let k = pair_index(u, v, n);
                let touching = self.pairs.get(k) < 2.0 * radius;
                self.contact(k, touching, || format!("robots {u}-{v}"));
            }
        }
        self.point_clearances.clear();
        for i in 0..n {
            let p = self.robots[i].position;
            // A contact is judged on the exact distance, not the weights' blended clearance.
            let (clearance, blended) = self.obstacles.nearest_and_clearance(&p);
            self.point_clearances.push(blended);
            let w = &self.scenario.world;
            let floor = p.z < w.floor + radius;
            let outside = (0..3).any(|a| p[a] < w.bounds_min[a] || p[a] > w.bounds_max[a]);
            // The floor is in the clearance too; an obstacle contact is one away from it.
            let obstacle = !floor && clearance.is_some_and(|d| d < radius);
            self.contact(pairs + 3 * i, obstacle, || format!("robot {i} - obstacle"));
            self.contact(pairs + 3 * i + 1, floor, || format!("robot {i} - floor"));
            self.contact(pairs + 3 * i + 2, outside, || format!("robot {i} - bounds"));
        }
    }

    fn contact(&mut self, slot: usize, touching: bool, what: impl FnOnce() -> String) {
        if touching && !self.in_contact[slot] {
            self.collisions.push(Collision {
                time: self.time,
                what: what(),
            });
        }
        self.in_contact[slot] = touching;
    }
}

/// The waypoint a scripted operator steers towards at `time`: the latest whose start time
/// has come.
pub fn operator_target(op: &Operator, time: f64) -> Option<Vec3> {
    op.waypoints
        .iter()
        .rev()
        .find(|w| w[0] <= time)
        .map(|w| Vec3::new(w[1], w[2], w[3]))
}

/// A scripted operator: the velocity segments active at `time` plus a proportional pull
/// (1/s) towards the latest waypoint whose start time has come, clipped to `max_speed`.
pub fn operator_input(op: &Operator, time: f64, position: &Vec3) -> Vec3 {
    let mut velocity = Vec3::zeros();
    for s in &op.segments {
        if time >= s[0] && time < s[1] {
            velocity += Vec3::new(s[2], s[3], s[4]);
        }
    }
    if let Some(target) = operator_target(op, time) {
        velocity += target - position;
    }
    within_max_speed(op, velocity)
}

/// `velocity` clipped to the operator's `max_speed`; zero if it is not a number (an
/// outside input can be anything).
fn within_max_speed(op: &Operator, velocity: Vec3) -> Vec3 {
    let speed = velocity.norm();
    if !speed.is_finite() {
        Vec3::zeros()
    } else if speed > op.max_speed {
        velocity * (op.max_speed / speed)
    } else {
        velocity
    }
}
