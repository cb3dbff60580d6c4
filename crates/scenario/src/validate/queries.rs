//! What the rest of the runtime asks a validated scenario.

use super::*;

impl Scenario {
    pub fn n(&self) -> usize {
        self.agents.positions.len()
    }

    /// What the config allows but a careful user would change, one sentence each, naming
    /// the key (`swarm check` and every run print them).
    pub fn warnings(&self) -> Vec<String> {
        let mut warnings = Vec::new();
        let special = self.agents.special;
        if self.n() > TUNED_TEAM && self.operators.iter().any(|o| o.agent == special) {
            warnings.push(format!(
                "agents.special = {special}: an operator steers the special agent; in teams \
                 larger than {TUNED_TEAM} the estimated frame then rotated against the true one \
                 (position error 9 cm at 12 robots, 1.1 m at 24, 6.5 m at 48, against 2.0, 3.9 \
                 and 1.1 cm with an inner robot no operator steers: docs/reference/scenario.md, \"Teams beyond six\")"
            ));
        }
        let channel = self.channel();
        if channel.states_are_late() {
            let h = channel.coupling_step_s();
            warnings.push(format!(
                "comms: a neighbour's state is up to h = {h:.4} s old when read (a broadcast \
                 period, the delay and its jitter); the power iteration's k2 must keep \
                 k2*lambda_max*h < 1.5, so its estimate converges and follows the team more \
                 slowly than on the ideal channel (docs/design/radio.md)"
            ));
        }
        warnings
    }

    /// `(γ + K_P·n)·dt`: explicit Euler on the consensus filters is stable below 2 (their
    /// stiffest mode is γ + K_P·λmax(L), with λmax(L) ≤ n for any graph on n agents).
    pub fn consensus_step(&self) -> f64 {
        let c = &self.consensus;
        (c.gamma + c.k_p * self.n() as f64) / self.rates.agent_hz
    }

    /// `(K_I·n·dt)² / ((γ + K_P·n)·dt)`: on a Laplacian mode λ the explicit step of the PI
    /// filters has the characteristic `μ² − (2 − a)μ + 1 − a + c² = 0` with
    /// `a = (γ + K_P λ)·dt`, `c = K_I λ·dt`; its roots stay inside the unit circle while
    /// `c² < a` (with `a < 2`, [`Scenario::consensus_step`]), and `c²/a` grows with λ, so
    /// λ = n is the worst case. Stable below 1.
    pub fn consensus_integral_step(&self) -> f64 {
        let c = &self.consensus;
        let (n, dt) = (self.n() as f64, 1.0 / self.rates.agent_hz);
        (c.k_i * n * dt).powi(2) / ((c.gamma + c.k_p * n) * dt)
    }

    /// `(1 − β)·(2·k_pos·D²·(n − 1) + k_anc)·dt`: the position estimator's range term,
    /// linearised, has gain 2·k_pos·ℓ² per link (ℓ < D, at most n − 1 links), plus the
    /// anchor gain, and its stiff modes see `1 − β` of it through the momentum β; its
    /// explicit step is stable below 2 (with [`crate::PositionScaling::Local`] each
    /// agent's Gershgorin row is held at the same figure).
    pub fn position_step(&self) -> f64 {
        let e = &self.estimator;
        let links = self.n().saturating_sub(1) as f64;
        (1.0 - e.position_momentum)
            * (2.0 * e.position_gain * self.weights.sensing_range.powi(2) * links + e.anchor_gain)
            / self.rates.agent_hz
    }

    pub fn start_positions(&self) -> Vec<Vec3> {
        self.agents
            .positions
            .iter()
            .map(|&p| Vec3::from(p))
            .collect()
    }

    pub fn is_operator(&self, agent: usize) -> bool {
        self.operators.iter().any(|o| o.agent == agent)
    }
}
