use super::*;

/// What one agent needs to know of the scenario: its identity, the team size, and the
/// parameters. No positions, no world.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    pub id: usize,
    pub n: usize,
    pub special: usize,
    pub weights: WeightParams,
    pub potential: PotentialParams,
    pub mode: EstimatorMode,
    pub gains: EigenGains,
    pub position_gain: f64,
    pub anchor_gain: f64,
    /// `estimator.position_momentum`, `estimator.position_scaling` ([`crate::position`]).
    pub position_momentum: f64,
    pub position_scaling: PositionScaling,
    /// `estimator.range_gate`, `estimator.link_hold` ([`crate::link_filter`]).
    pub range_gate: f64,
    pub link_hold: f64,
    pub consensus: Consensus,
    pub controller: Controller,
    /// Whether an operator steers this robot (its own configuration, not a measurement).
    pub steered: bool,
    /// How many robots operators steer (the scenario's, known to every agent).
    pub operators: usize,
    /// The largest operator `max_speed` of the scenario, m/s: the bound of the
    /// operators' mean input that team steering adds to a follower's command.
    pub operator_speed: f64,
    /// Seconds without news of a robot after which this agent counts it gone
    /// ([`scenario::Scenario::member_timeout_s`]: longer on a radio that delays and loses).
    pub member_timeout: f64,
    /// The relative rounding of a certificate channel as the neighbours' states carry it:
    /// `f16`'s unit roundoff on the wire ([`messages::compact::F16_UNIT_ROUNDOFF`]),
    /// which every runtime's exchange goes through; zero where states are exchanged
    /// exactly (a unit test's agents, stepped on each other's states).
    pub wire_rounding: f64,
    /// How v̂'s estimate of λ7 is read ([`Lambda7Reading`]).
    pub reading: Lambda7Reading,
}

/// Where v̂'s estimate of λ7 comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lambda7Reading {
    /// The normalisation's fixed point `(k3/k2)(1 − v̄2)` as it is.
    Normalisation,
    /// That reading held within a band of the Kato–Temple end of v̂'s Rayleigh quotient's
    /// interval ([`crate::reading`]). On the ideal channel only: on a radio, where the
    /// averages it reads come from late states, it held the barrier on fewer seeds than
    /// the reading as it is (docs/design/estimation.md).
    Interval,
}

impl Lambda7Reading {
    /// The reading a run's agents use: the interval's on the ideal channel only (no
    /// `[comms]`, or one that changes nothing), where every neighbour's state arrives at
    /// the next step.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        if scenario.channel().is_ideal() {
            Self::Interval
        } else {
            Self::Normalisation
        }
    }
}

impl AgentConfig {
    pub fn from_scenario(scenario: &Scenario, id: usize) -> Self {
        Self {
            id,
            n: scenario.n(),
            special: scenario.agents.special,
            weights: scenario.weights,
            potential: scenario.potential,
            mode: scenario.estimator.mode,
            gains: scenario.estimator.gains(),
            position_gain: scenario.estimator.position_gain,
            anchor_gain: scenario.estimator.anchor_gain,
            position_momentum: scenario.estimator.position_momentum,
            position_scaling: scenario.estimator.position_scaling,
            range_gate: scenario.estimator.effective_range_gate(&scenario.sensing),
            link_hold: scenario.estimator.link_hold,
            consensus: scenario.consensus,
            controller: scenario.controller,
            steered: scenario.operators.iter().any(|op| op.agent == id),
            operators: scenario.operators.len(),
            operator_speed: scenario
                .operators
                .iter()
                .map(|op| op.max_speed)
                .fold(0.0, f64::max),
            member_timeout: scenario.member_timeout_s(),
            wire_rounding: messages::compact::F16_UNIT_ROUNDOFF,
            reading: Lambda7Reading::for_scenario(scenario),
        }
    }

    /// `λb = λmin + barrier_margin`, where the barrier law holds μ̂.
    pub fn barrier_level(&self) -> f64 {
        self.potential.lambda_min + self.controller.barrier_margin
    }

    /// `β_i / α`, this robot's share of the rate at which the team may lower μ towards λb
    /// (the safety filter's level condition): the operated robots share it, the others
    /// never lower μ.
    ///
    /// With team steering every robot carries an intent: the operated robots share half
    /// the rate, the others the other half.
    pub fn level_share(&self) -> f64 {
        let k = self.operators;
        match self.controller.steering {
            _ if k == 0 => 0.0,
            Steering::Individual if self.steered => 1.0 / k as f64,
            Steering::Individual => 0.0,
            Steering::Team if self.steered => 0.5 / k as f64,
            Steering::Team if self.n > k => 0.5 / (self.n - k) as f64,
            Steering::Team => 0.0,
        }
    }

    /// The safety filter's `ℓ_stop`: `controller.clearance_stop`, or the middle of the
    /// collision band when that is 0.
    pub fn clearance_stop(&self) -> f64 {
        let c = self.controller.clearance_stop;
        if c > 0.0 {
            c
        } else {
            0.5 * (self.weights.min_clearance + self.weights.safe_clearance)
        }
    }

    /// `m_i`, this robot's share of the barrier law's correction: `controller.operator_share`
    /// for an operator-steered robot, 1 for the others.
    pub fn barrier_share(&self) -> f64 {
        if self.steered {
            self.controller.operator_share
        } else {
            1.0
        }
    }

    pub fn is_special(&self) -> bool {
        self.id == self.special
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(overrides: &[&str]) -> Lambda7Reading {
        let team = "[agents]\npositions = [[0, 0, 1], [3, 0, 1], [0, 3, 1], [0, 0, 4], [3, 3, 4]]\nspecial = 0\n";
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let scenario = Scenario::from_toml_str(team, "reading", &overrides).expect("valid");
        AgentConfig::from_scenario(&scenario, 0).reading
    }

    #[test]
    fn the_interval_is_read_only_where_states_arrive_at_every_step() {
        assert_eq!(reading(&[]), Lambda7Reading::Interval);
        // A table that changes nothing is the ideal channel.
        assert_eq!(reading(&["comms.loss=0"]), Lambda7Reading::Interval);
        assert_eq!(
            reading(&["comms.rate_hz=100"]),
            Lambda7Reading::Normalisation
        );
        assert_eq!(
            reading(&["comms.delay=0.02"]),
            Lambda7Reading::Normalisation
        );
        assert_eq!(
            reading(&["comms.loss=0.1", "comms.burst=3"]),
            Lambda7Reading::Normalisation
        );
    }
}
