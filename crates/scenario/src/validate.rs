use rigidity::weights::{Obstacles, pair_weights, weighted_framework};
use rigidity::{RigidityError, Vec3, null_space_basis};

use crate::{ConfigError, ControlLaw, EstimatorMode, Fault, FaultScript, Quadrotor, Scenario};

mod barrier;
mod comms;
mod queries;
mod start;
pub use start::*;

const GRAVITY: f64 = 9.81;

/// Largest `stiffness · dt` accepted for the eigenvector estimator's explicit step.
const STEP_MARGIN: f64 = 1.5;

/// Highest physics (and so agent) rate: beyond it a single simulated second takes minutes.
pub const MAX_RATE_HZ: f64 = 100_000.0;

/// The barrier law's rates must stay this many times below the loop's critical rate.
pub const LOOP_GAIN_MARGIN: f64 = 4.0;

/// The rate `κ` (1/s) at which a rate-shaped loop `ξ = −κ (λ − λ*) ĝ/‖ĝ‖²` closed
/// through the quadrotors' velocity tracking starts to oscillate: the loop is
/// `L(s) = κ e^{−sT} P(s)/s` with `P(s) = (kd s + kp)/(τ s³ + s² + kd s + kp)` (reference
/// point to position, drag compensated, first-order attitude lag `τ`, one agent step `T`
/// of delay), and `κ` is its gain at the phase crossover: `1/|P(jω)/(jω)|` where the
/// phase reaches −180°.
pub fn critical_loop_rate(q: &Quadrotor, agent_hz: f64) -> f64 {
    let (kp, kd, tau, delay) = (q.kp, q.kd, q.attitude_time_constant, 1.0 / agent_hz);
    let mut omega: f64 = 1e-3;
    let mut last_denominator_phase = 0.0;
    let mut unwrapped = 0.0;
    while omega < 1e5 {
        let (re, im) = (kp - omega * omega, kd * omega - tau * omega.powi(3));
        let phase = im.atan2(re);
        let mut step = phase - last_denominator_phase;
        if step > std::f64::consts::PI {
            step -= std::f64::consts::TAU;
        } else if step < -std::f64::consts::PI {
            step += std::f64::consts::TAU;
        }
        unwrapped += step;
        last_denominator_phase = phase;
        let loop_phase =
            (kd * omega).atan2(kp) - unwrapped - std::f64::consts::FRAC_PI_2 - omega * delay;
        if loop_phase <= -std::f64::consts::PI {
            let gain = (kd * omega).hypot(kp) / re.hypot(im) / omega;
            return 1.0 / gain;
        }
        omega *= 1.002;
    }
    f64::INFINITY
}

/// Refuses NaN and infinities anywhere in the tree (TOML has `nan` and `inf` literals).
pub(crate) fn refuse_non_finite(value: &toml::Value, path: &str) -> Result<(), ConfigError> {
    match value {
        toml::Value::Float(x) if !x.is_finite() => {
            Err(ConfigError::invalid(path, x, "must be a finite number"))
        }
        toml::Value::Table(table) => table.iter().try_for_each(|(k, v)| {
            let child = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            refuse_non_finite(v, &child)
        }),
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| refuse_non_finite(v, &format!("{path}[{i}]"))),
        _ => Ok(()),
    }
}

fn require(
    ok: bool,
    key: impl Into<String>,
    value: impl ToString,
    reason: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, value, reason))
    }
}

fn positive(key: &str, value: f64) -> Result<(), ConfigError> {
    require(value > 0.0, key, value, "must be > 0")
}

fn non_negative(key: &str, value: f64) -> Result<(), ConfigError> {
    require(value >= 0.0, key, value, "must be >= 0")
}

fn is_whole_multiple(a: f64, b: f64) -> bool {
    let ratio = a / b;
    ratio >= 1.0 - 1e-9 && (ratio - ratio.round()).abs() < 1e-9
}

/// Rigidity-crate parameter errors, with the table's name in front of the key.
fn in_table(table: &str, error: RigidityError) -> ConfigError {
    match error {
        RigidityError::InvalidParameter { key, value, reason } => {
            ConfigError::invalid(format!("{table}.{key}"), value, reason)
        }
        other => ConfigError::invalid(table, "?", other.to_string()),
    }
}

/// The most physics ticks one run may take: 1e10, 116 simulated days at 1 kHz (a run
/// of the paper's team takes ~5 ms of wall time per simulated second in one process).
pub const MAX_TICKS: f64 = 1e10;

/// Momentum `β` at or above this is refused: the stiff modes would ring at `√β` per step,
/// undamped in practice.
pub const MAX_MOMENTUM: f64 = 0.99;

impl Scenario {
    /// Checks every value on its own and against the others. The start's rigidity and
    /// the gain conditions need the obstacles: see [`start_report`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        // In this order: a value's own check comes before the checks that combine it.
        self.validate_team()?;
        self.validate_world()?;
        self.validate_sensing()?;
        self.validate_estimator_and_controller()?;
        self.validate_dynamics_and_rates()?;
        self.validate_consensus()?;
        self.validate_comms()?;
        self.validate_faults()?;
        self.validate_operators_and_duration()?;
        Ok(())
    }

    /// The name, the duration and the team.
    fn validate_team(&self) -> Result<(), ConfigError> {
        require(
            !self.name.trim().is_empty() && !self.name.contains('/'),
            "name",
            &self.name,
            "must be non-empty, without '/'",
        )?;
        positive("duration", self.duration)?;

        let n = self.agents.positions.len();
        require(
            n >= 3,
            "agents.positions",
            format!("{n} positions"),
            "need at least 3 agents for lambda7",
        )?;
        require(
            n <= messages::MAX_TEAM,
            "agents.positions",
            format!("{n} positions"),
            &format!(
                "at most {} agents: the capacity of every per-robot array a broadcast and the wire carry",
                messages::MAX_TEAM
            ),
        )?;
        require(
            self.agents.special < n,
            "agents.special",
            self.agents.special,
            &format!("must index one of the {n} agents"),
        )?;
        non_negative(
            "agents.initial_guess_noise",
            self.agents.initial_guess_noise,
        )?;
        Ok(())
    }

    /// The world box and its obstacles, and that every robot starts inside it, clear of them.
    fn validate_world(&self) -> Result<(), ConfigError> {
        let w = &self.world;
        for axis in 0..3 {
            require(
                w.bounds_min[axis] < w.bounds_max[axis],
                format!("world.bounds_min[{axis}]"),
                w.bounds_min[axis],
                "must be < world.bounds_max on every axis",
            )?;
        }
        positive("world.robot_radius", w.robot_radius)?;
        non_negative("world.clearance_blend", w.clearance_blend)?;
        for (k, b) in w.boxes.iter().enumerate() {
            for axis in 0..3 {
                positive(
                    &format!("world.boxes[{k}].half_extents[{axis}]"),
                    b.half_extents[axis],
                )?;
            }
        }
        for (k, c) in w.cylinders.iter().enumerate() {
            positive(&format!("world.cylinders[{k}].radius"), c.radius)?;
            require(
                c.z_min < c.z_max,
                format!("world.cylinders[{k}].z_min"),
                c.z_min,
                "must be < z_max",
            )?;
        }
        for (k, s) in w.spheres.iter().enumerate() {
            positive(&format!("world.spheres[{k}].radius"), s.radius)?;
        }
        for (i, p) in self.agents.positions.iter().enumerate() {
            let inside = (0..3).all(|a| p[a] > w.bounds_min[a] && p[a] < w.bounds_max[a]);
            require(
                inside,
                format!("agents.positions[{i}]"),
                format!("{p:?}"),
                "must lie inside world.bounds_min..bounds_max",
            )?;
            require(
                p[2] > w.floor + w.robot_radius,
                format!("agents.positions[{i}]"),
                format!("{p:?}"),
                "must be above world.floor + world.robot_radius",
            )?;
            for (j, q) in self.agents.positions.iter().enumerate().skip(i + 1) {
                let d = (Vec3::from(*p) - Vec3::from(*q)).norm();
                require(
                    d > self.weights.min_clearance,
                    format!("agents.positions[{j}]"),
                    format!("{q:?}"),
                    &format!("is {d:.3} m from agent {i}: must be > weights.min_clearance"),
                )?;
            }
        }
        Ok(())
    }

    /// Sensing noise and faults, the weights and the potential.
    fn validate_sensing(&self) -> Result<(), ConfigError> {
        non_negative("sensing.range_noise", self.sensing.range_noise)?;
        non_negative("sensing.bearing_noise", self.sensing.bearing_noise)?;
        let probability = |key: &str, value: f64| {
            require(
                (0.0..1.0).contains(&value),
                key,
                value,
                "must be a probability in [0, 1)",
            )
        };
        probability("sensing.dropout", self.sensing.dropout)?;
        probability("sensing.outliers.rate", self.sensing.outliers.rate)?;
        require(
            self.sensing.outliers.size.abs() <= self.weights.sensing_range,
            "sensing.outliers.size",
            self.sensing.outliers.size,
            "must be within ±weights.sensing_range",
        )?;
        require(
            (0.0..=1.0).contains(&self.sensing.latency),
            "sensing.latency",
            self.sensing.latency,
            "must be in [0, 1] s",
        )?;
        non_negative("estimator.range_gate", self.estimator.range_gate)?;
        require(
            self.estimator.range_gate == 0.0 || self.estimator.link_hold > 0.0,
            "estimator.link_hold",
            self.estimator.link_hold,
            "must be > 0 while estimator.range_gate is on (a gated range is bridged for link_hold)",
        )?;
        require(
            (0.0..=1.0).contains(&self.estimator.link_hold),
            "estimator.link_hold",
            self.estimator.link_hold,
            "must be in [0, 1] s",
        )?;
        self.weights
            .validate()
            .map_err(|e| in_table("weights", e))?;
        self.potential
            .validate()
            .map_err(|e| in_table("potential", e))?;
        Ok(())
    }

    /// The estimator and its gains, the controller.
    fn validate_estimator_and_controller(&self) -> Result<(), ConfigError> {
        let e = &self.estimator;
        positive("estimator.position_gain", e.position_gain)?;
        positive("estimator.anchor_gain", e.anchor_gain)?;
        require(
            (0.0..MAX_MOMENTUM).contains(&e.position_momentum),
            "estimator.position_momentum",
            e.position_momentum,
            &format!("must be in [0, {MAX_MOMENTUM})"),
        )?;
        for (table, g) in [
            ("estimator.projected", e.projected),
            ("estimator.paper", e.paper),
        ] {
            positive(&format!("{table}.k1"), g.k1)?;
            positive(&format!("{table}.k2"), g.k2)?;
            positive(&format!("{table}.k3"), g.k3)?;
            require(
                (0.0..MAX_MOMENTUM).contains(&g.momentum),
                format!("{table}.momentum"),
                g.momentum,
                &format!("must be in [0, {MAX_MOMENTUM})"),
            )?;
        }
        positive("consensus.gamma", self.consensus.gamma)?;
        positive("consensus.k_p", self.consensus.k_p)?;
        positive("consensus.k_i", self.consensus.k_i)?;
        positive("controller.max_speed", self.controller.max_speed)?;
        non_negative("controller.warmup", self.controller.warmup)?;
        non_negative("controller.settle_time", self.controller.settle_time)?;
        non_negative(
            "controller.recovery_timeout",
            self.controller.recovery_timeout,
        )?;
        require(
            self.controller.warmup < self.duration,
            "controller.warmup",
            self.controller.warmup,
            "must be shorter than duration",
        )?;
        non_negative(
            "controller.warmup_tolerance",
            self.controller.warmup_tolerance,
        )?;
        non_negative("controller.warmup_cap", self.controller.warmup_cap)?;
        self.validate_barrier_law()?;
        Ok(())
    }

    /// The quadrotor model and the rates.
    fn validate_dynamics_and_rates(&self) -> Result<(), ConfigError> {
        let q = &self.quadrotor;
        non_negative("quadrotor.drag", q.drag)?;
        require(
            q.max_thrust > GRAVITY,
            "quadrotor.max_thrust",
            q.max_thrust,
            "must exceed gravity (9.81 m/s^2) to hover",
        )?;
        require(
            q.max_tilt_deg > 0.0 && q.max_tilt_deg < 90.0,
            "quadrotor.max_tilt_deg",
            q.max_tilt_deg,
            "must be in (0, 90)",
        )?;
        positive("quadrotor.attitude_time_constant", q.attitude_time_constant)?;
        positive("quadrotor.kp", q.kp)?;
        positive("quadrotor.kd", q.kd)?;

        let r = &self.rates;
        positive("rates.agent_hz", r.agent_hz)?;
        positive("rates.physics_hz", r.physics_hz)?;
        positive("rates.log_hz", r.log_hz)?;
        require(
            r.physics_hz <= MAX_RATE_HZ,
            "rates.physics_hz",
            r.physics_hz,
            &format!(
                "must be at most {MAX_RATE_HZ} Hz (each simulated second costs physics_hz RK4 steps per robot)"
            ),
        )?;
        require(
            is_whole_multiple(r.physics_hz, r.agent_hz),
            "rates.physics_hz",
            r.physics_hz,
            "must be a whole multiple of rates.agent_hz",
        )?;
        require(
            is_whole_multiple(r.agent_hz, r.log_hz),
            "rates.log_hz",
            r.log_hz,
            "must divide rates.agent_hz into a whole number",
        )?;
        require(
            q.attitude_time_constant * r.physics_hz >= 2.0,
            "rates.physics_hz",
            r.physics_hz,
            "too slow for quadrotor.attitude_time_constant (need >= 2 steps per time constant)",
        )?;
        Ok(())
    }

    /// The consensus filters and the position estimator's steps.
    fn validate_consensus(&self) -> Result<(), ConfigError> {
        let e = &self.estimator;
        let r = &self.rates;
        let c = &self.consensus;
        let consensus_step = self.consensus_step();
        require(
            consensus_step < 2.0,
            "consensus.k_p",
            c.k_p,
            &format!(
                "with consensus.gamma = {} and rates.agent_hz = {}: (gamma + k_p*n)*dt = {:.2} must be < 2 for a stable explicit step",
                c.gamma, r.agent_hz, consensus_step
            ),
        )?;
        let integral_step = self.consensus_integral_step();
        require(
            integral_step < 1.0,
            "consensus.k_i",
            c.k_i,
            &format!(
                "with consensus.gamma = {}, k_p = {} and rates.agent_hz = {}: (k_i*n*dt)^2 / ((gamma + k_p*n)*dt) = {:.2} must be < 1 for a stable explicit step of the integral",
                c.gamma, c.k_p, r.agent_hz, integral_step
            ),
        )?;
        let position_step = self.position_step();
        require(
            position_step < 2.0,
            "estimator.position_gain",
            e.position_gain,
            &format!(
                "with estimator.anchor_gain = {}, position_momentum = {} and rates.agent_hz = {}: (1 - momentum)*(2*k_pos*D^2*(n-1) + k_anc)*dt = {:.2} must be < 2 for a stable explicit step",
                e.anchor_gain, e.position_momentum, r.agent_hz, position_step
            ),
        )?;
        Ok(())
    }

    /// The scripted faults.
    fn validate_faults(&self) -> Result<(), ConfigError> {
        let n = self.agents.positions.len();
        for (k, fault) in self.faults.iter().enumerate() {
            let key = |field: &str| format!("faults[{k}].{field}");
            let agent_exists = |agent: usize| {
                require(
                    agent < n,
                    key("agent"),
                    agent,
                    &format!("must index one of the {n} agents"),
                )
            };
            require(
                fault.at() >= 0.0 && fault.at() < self.duration,
                key("at"),
                fault.at(),
                &format!("must be in [0, duration = {})", self.duration),
            )?;
            match *fault {
                Fault::Stall {
                    agent, duration, ..
                } => {
                    agent_exists(agent)?;
                    positive(&key("duration"), duration)?;
                }
                Fault::Kill { agent, .. } => agent_exists(agent)?,
                Fault::Restart { agent, at } => {
                    agent_exists(agent)?;
                    require(
                        self.faults.as_slice().agent_down(agent, at - 1e-9),
                        key("at"),
                        at,
                        &format!(
                            "restarts agent {agent}, which is not dead then: a [[faults]] kind = \"kill\" of it must come first"
                        ),
                    )?;
                }
                Fault::KillWorld { .. } => {}
                Fault::DropLink { link, duration, .. } => {
                    require(
                        link[0] < n && link[1] < n && link[0] != link[1],
                        key("link"),
                        format!("{link:?}"),
                        &format!("must be two different agents of the {n}"),
                    )?;
                    positive(&key("duration"), duration)?;
                }
            }
        }
        Ok(())
    }

    /// The operators, the barrier's operator filter, and the ticks a run takes.
    fn validate_operators_and_duration(&self) -> Result<(), ConfigError> {
        let n = self.agents.positions.len();
        let mut seen = Vec::new();
        for (k, op) in self.operators.iter().enumerate() {
            require(
                op.agent < n,
                format!("operators[{k}].agent"),
                op.agent,
                &format!("must index one of the {n} agents"),
            )?;
            require(
                !seen.contains(&op.agent),
                format!("operators[{k}].agent"),
                op.agent,
                "already has an operator",
            )?;
            seen.push(op.agent);
            positive(&format!("operators[{k}].max_speed"), op.max_speed)?;
            require(
                op.max_speed <= self.controller.max_speed,
                format!("operators[{k}].max_speed"),
                op.max_speed,
                "must not exceed controller.max_speed",
            )?;
            for pair in op.waypoints.windows(2).enumerate() {
                let (m, w) = pair;
                require(
                    w[1][0] >= w[0][0],
                    format!("operators[{k}].waypoints[{}]", m + 1),
                    w[1][0],
                    "start times must not decrease",
                )?;
            }
            for (m, s) in op.segments.iter().enumerate() {
                require(
                    s[1] > s[0],
                    format!("operators[{k}].segments[{m}]"),
                    format!("{s:?}"),
                    "t_end must be > t_start",
                )?;
            }
        }
        let c = &self.controller;
        if c.law == ControlLaw::Barrier {
            let limit = critical_loop_rate(&self.quadrotor, self.rates.agent_hz) / LOOP_GAIN_MARGIN;
            for (key, rate) in [
                ("controller.barrier_rate", c.barrier_rate),
                ("controller.recovery_rate", c.recovery_rate),
                ("controller.filter_rate", c.filter_rate),
                ("controller.clearance_rate", c.clearance_rate),
            ] {
                require(
                    rate <= limit,
                    key,
                    rate,
                    &format!(
                        "must be <= {limit:.2} 1/s: the quadrotors' velocity tracking (quadrotor.kp, kd, attitude_time_constant) makes the loop oscillate above {:.2} 1/s, and the bound keeps a gain margin of {LOOP_GAIN_MARGIN}",
                        limit * LOOP_GAIN_MARGIN
                    ),
                )?;
            }
        }
        // After the rates' own checks: the ticks a run takes.
        let ticks = self.duration * self.rates.physics_hz;
        require(
            ticks <= MAX_TICKS,
            "duration",
            format!("{:?}", self.duration),
            &format!(
                "at most {MAX_TICKS:e} physics ticks a run ({} s at rates.physics_hz = {}): no run could finish it",
                MAX_TICKS / self.rates.physics_hz.max(1e-300),
                self.rates.physics_hz
            ),
        )?;
        Ok(())
    }
}
