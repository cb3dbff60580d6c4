use super::*;

impl Scenario {
    /// The radio (`[comms]`).
    pub(super) fn validate_comms(&self) -> Result<(), ConfigError> {
        let Some(c) = &self.comms else {
            return Ok(());
        };
        if let Some(hz) = c.rate_hz {
            positive("comms.rate_hz", hz)?;
            require(
                is_whole_multiple(self.rates.agent_hz, hz),
                "comms.rate_hz",
                hz,
                &format!(
                    "must divide rates.agent_hz = {} into a whole number",
                    self.rates.agent_hz
                ),
            )?;
        }
        require(
            (0.0..1.0).contains(&c.loss),
            "comms.loss",
            c.loss,
            "must be a probability in [0, 1)",
        )?;
        require(
            c.burst >= 1.0,
            "comms.burst",
            c.burst,
            "must be >= 1 (messages)",
        )?;
        // The bad state of a Gilbert–Elliott channel is left with probability 1 / burst;
        // it is entered with loss / (burst (1 − loss)), a probability only while that is
        // at most 1.
        require(
            c.loss <= c.burst / (1.0 + c.burst) + 1e-12,
            "comms.burst",
            c.burst,
            &format!(
                "is too short for comms.loss = {}: losses that frequent come in bursts of at least loss / (1 - loss) = {:.3} messages",
                c.loss,
                c.loss / (1.0 - c.loss)
            ),
        )?;
        require(
            (0.0..=1.0).contains(&c.delay),
            "comms.delay",
            c.delay,
            "must be in [0, 1] s",
        )?;
        require(
            (0.0..=1.0).contains(&c.jitter),
            "comms.jitter",
            c.jitter,
            "must be in [0, 1] s",
        )?;
        if let Some(range) = c.range {
            positive("comms.range", range)?;
        }
        Ok(())
    }
}
