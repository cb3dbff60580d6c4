//! The scenario configuration: one TOML file describes a run (agents, world, sensing,
//! weights, potential, estimator, controller, quadrotor model, operators, rates, seed).
//!
//! Loading goes through three gates, each refusing with a message that names the key
//! and the value: TOML syntax and unknown keys (serde), non-finite numbers anywhere in
//! the tree, and [`Scenario::validate`], which checks values, their consistency, the
//! start's rigidity (Assumption III.4) and the estimator gain conditions of docs/design/math.md.

mod config;
pub mod gains;
pub mod generate;
pub mod layout;
pub mod levels;
mod overrides;
mod validate;

pub use config::*;
pub use overrides::{apply_override, with_run_flags};
pub use validate::{LOOP_GAIN_MARGIN, StartReport, critical_loop_rate, start_report};

use std::path::Path;

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The I/O error is in the message and not also a `source`: a printed chain would
    /// say it twice.
    #[error("cannot read {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    #[error("{key} = {value}: {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
}

impl ConfigError {
    pub(crate) fn invalid(
        key: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl Scenario {
    /// Reads, overrides (`KEY=VALUE` with dotted keys), parses and validates a scenario.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: name.clone(),
            cause,
        })?;
        Self::from_toml_str(&text, &name, overrides)
    }

    /// As [`Scenario::load`], from TOML text; `origin` names it in messages.
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        overrides: &[String],
    ) -> Result<Self, ConfigError> {
        let mut tree: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Parse {
                    path: origin.to_owned(),
                    message: e.message().to_owned(),
                })?;
        for assignment in overrides {
            apply_override(&mut tree, assignment)?;
        }
        validate::refuse_non_finite(&toml::Value::Table(tree.clone()), "")?;
        let derived_levels = levels::take_auto(&mut tree)?;
        let given: Vec<&str> = gains::DERIVED_KEYS
            .into_iter()
            .chain(gains::DERIVED_CHOICES)
            .filter(|key| gains::given(&tree, key))
            .collect();
        let mut scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(tree))
            .map_err(|e: serde_path_to_error::Error<toml::de::Error>| {
                let at = e.path().to_string();
                let message = e.inner().message().to_owned();
                ConfigError::Parse {
                    path: origin.to_owned(),
                    // `.` is the root: the message alone says it (a missing top-level key).
                    message: if at == "." {
                        message
                    } else {
                        format!("{at}: {message}")
                    },
                }
            })?;
        if let Some(layout) = &scenario.agents.layout {
            if !scenario.agents.positions.is_empty() {
                return Err(ConfigError::invalid(
                    "agents.layout",
                    layout.kind.as_str(),
                    "give agents.positions or agents.layout, not both",
                ));
            }
            scenario.agents.positions = layout::generate(layout)?;
        }
        gains::apply(&mut scenario, |key| given.contains(&key));
        levels::apply(&mut scenario, &derived_levels);
        scenario
            .validate()
            .map_err(|e| scenario.name_the_layout(e))?;
        Ok(scenario)
    }

    /// The resolved scenario (defaults filled in) as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serializes")
    }

    /// A fingerprint of the resolved scenario: FNV-1a (64 bit) of [`Scenario::to_toml`],
    /// Every process of a run must load a scenario with the same one.
    pub fn config_hash(&self) -> u64 {
        self.to_toml()
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
            })
    }

    /// Refuses the oracle baseline where truth must not reach the agents (`what`: the
    /// program that refuses it).
    pub fn refuse_oracle(&self, what: &str) -> Result<(), ConfigError> {
        if self.estimator.mode == EstimatorMode::Oracle {
            return Err(ConfigError::invalid(
                "estimator.mode",
                "\"oracle\"",
                format!(
                    "the oracle feeds the controller the truth and runs only in one process (swarm sim); {what} refuses it"
                ),
            ));
        }
        Ok(())
    }

    /// Refuses a `kill_world` fault where there is no world-sim process to kill.
    pub fn refuse_world_kill(&self, what: &str) -> Result<(), ConfigError> {
        match self
            .faults
            .iter()
            .position(|f| matches!(f, Fault::KillWorld { .. }))
        {
            Some(k) => Err(ConfigError::invalid(
                format!("faults[{k}].kind"),
                "\"kill_world\"",
                format!(
                    "kills the world-sim process of a multi-process run (swarm launch); {what} runs the world in its own process and refuses it"
                ),
            )),
            None => Ok(()),
        }
    }
}
