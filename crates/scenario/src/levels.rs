//! Barrier levels that follow the team: `controller.barrier_margin` and
//! `potential.lambda_safe` given as `"auto"` (or not given at all) are derived from the
//! start's λ7 and the user's `potential.lambda_min`, so that a rule chosen at six robots
//! carries over to forty-eight, where λ7 is an order of magnitude smaller.
//!
//! With the room `r = λ7(0) − λmin` between the start and the floor the user chose:
//!
//! - `barrier_margin = r / 3`: the barrier level `λb = λmin + r/3` keeps a third of the
//!   room below it for what the estimate and the one-step linearisation may miss;
//! - `lambda_safe = λmin + 2r/3`: a team left alone recovers to two thirds of the room,
//!   below its start, so that it is not pushed back into its start shape.
//!
//! `λ7(0)` is that of the start weighted without obstacles (an upper bound of the real
//! one, as for the derived gains); `swarm check` prints what was derived and why.

use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};

use crate::{ConfigError, Scenario};

/// The level keys that `"auto"` (or absence) derives.
pub const LEVEL_KEYS: [&str; 2] = ["controller.barrier_margin", "potential.lambda_safe"];
/// `λb − λmin` as a share of the room `λ7(0) − λmin`.
pub const MARGIN_SHARE: f64 = 1.0 / 3.0;
/// `λsafe − λmin` as a share of the room.
pub const SAFE_SHARE: f64 = 2.0 / 3.0;

/// Which of [`LEVEL_KEYS`] the config leaves to the derivation; an `"auto"` value is taken
/// out of the tree (the field's default stands in until [`apply`]), any other string is
/// refused by name.
pub(crate) fn take_auto(tree: &mut toml::Table) -> Result<Vec<&'static str>, ConfigError> {
    let mut derived = Vec::new();
    for key in LEVEL_KEYS {
        let (table, field) = key.split_once('.').expect("dotted");
        let slot = tree.get_mut(table).and_then(|t| t.as_table_mut());
        match slot.as_ref().and_then(|t| t.get(field)) {
            None => derived.push(key),
            Some(toml::Value::String(s)) if s == "auto" => {
                slot.expect("present").remove(field);
                derived.push(key);
            }
            Some(toml::Value::String(s)) => {
                return Err(ConfigError::invalid(
                    key,
                    format!("{s:?}"),
                    "expected a number or \"auto\"",
                ));
            }
            Some(_) => {}
        }
    }
    Ok(derived)
}

/// What the rule gives for a start λ7 and a λmin: `(barrier_margin, lambda_safe)`.
pub fn rule(lambda7_start: f64, lambda_min: f64) -> (f64, f64) {
    let room = lambda7_start - lambda_min;
    (MARGIN_SHARE * room, lambda_min + SAFE_SHARE * room)
}

/// The start's λ7 without obstacles, when the start is infinitesimally rigid.
pub fn start_lambda7(scenario: &Scenario) -> Option<f64> {
    if scenario.n() < 3 {
        return None;
    }
    let positions = scenario.start_positions();
    let pairs = pair_weights(&scenario.weights, &positions, &NoObstacles);
    let spectrum = weighted_framework(positions, &pairs).ok()?.spectrum();
    spectrum
        .is_infinitesimally_rigid()
        .then(|| spectrum.lambda7())
}

/// Sets the derived levels; a start with no rigidity keeps the defaults (the validation
/// then refuses it for that).
pub(crate) fn apply(scenario: &mut Scenario, derived: &[&str]) {
    if derived.is_empty() {
        return;
    }
    let Some(lambda7) = start_lambda7(scenario) else {
        return;
    };
    if lambda7 <= scenario.potential.lambda_min {
        return;
    }
    let (margin, safe) = rule(lambda7, scenario.potential.lambda_min);
    if derived.contains(&"controller.barrier_margin") {
        scenario.controller.barrier_margin = margin;
    }
    if derived.contains(&"potential.lambda_safe") {
        scenario.potential.lambda_safe = safe;
    }
}
