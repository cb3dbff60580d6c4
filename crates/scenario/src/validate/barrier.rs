use super::*;

/// The most eigenvalues `controller.cluster_size` may take (λ7 … λ12).
pub const MAX_CLUSTER_SIZE: usize = 6;

impl Scenario {
    /// The barrier law's keys of `[controller]` (nothing to check under the paper's law).
    pub(super) fn validate_barrier_law(&self) -> Result<(), ConfigError> {
        let c = &self.controller;
        if c.law != ControlLaw::Barrier {
            return Ok(());
        }
        positive("controller.barrier_rate", c.barrier_rate)?;
        positive("controller.recovery_rate", c.recovery_rate)?;
        non_negative("controller.barrier_margin", c.barrier_margin)?;
        positive("controller.cluster_width", c.cluster_width)?;
        require(
            (2..=MAX_CLUSTER_SIZE).contains(&c.cluster_size),
            "controller.cluster_size",
            c.cluster_size,
            &format!("must be in 2..={MAX_CLUSTER_SIZE}"),
        )?;
        require(
            c.cluster_size == 2 || self.estimator.mode == EstimatorMode::Oracle,
            "controller.cluster_size",
            c.cluster_size,
            "must be 2 unless estimator.mode = \"oracle\": the agents estimate two eigenvectors (λ7's and λ8's)",
        )?;
        positive("controller.clearance_rate", c.clearance_rate)?;
        require(
            c.filter_rate >= c.barrier_rate,
            "controller.filter_rate",
            c.filter_rate,
            &format!(
                "must be >= controller.barrier_rate = {} (the filter must leave the law its own rate)",
                c.barrier_rate
            ),
        )?;
        non_negative("controller.clearance_stop", c.clearance_stop)?;
        require(
            c.clearance_stop == 0.0 || c.clearance_stop > 2.0 * self.world.robot_radius,
            "controller.clearance_stop",
            c.clearance_stop,
            &format!(
                "must be 0 (the middle of the collision band) or more than two robot radii = {} m",
                2.0 * self.world.robot_radius
            ),
        )?;
        require(
            c.operator_share > 0.0 && c.operator_share <= 1.0,
            "controller.operator_share",
            c.operator_share,
            "must be in (0, 1]",
        )?;

        let barrier_level = self.potential.lambda_min + c.barrier_margin;
        require(
            self.potential.lambda_safe > barrier_level,
            "potential.lambda_safe",
            self.potential.lambda_safe,
            &format!(
                "must exceed potential.lambda_min + controller.barrier_margin = {barrier_level} with controller.law = \"barrier\""
            ),
        )?;
        Ok(())
    }
}
