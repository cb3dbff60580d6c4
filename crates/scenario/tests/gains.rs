//! `estimator.gains = "auto"`: the derived gains against the rules computed by hand, given
//! keys kept, the fixed defaults under "explicit", and a team the fixed gains refuse.

use scenario::{GainsMode, Scenario};

const GAIN_KEYS: [&str; 6] = [
    "gamma",
    "k_p",
    "k_i",
    "position_gain",
    "anchor_gain",
    "projected",
];

/// The default scenario with its hand-tuned gain lines removed.
fn default_without_gains() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    );
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !GAIN_KEYS.iter().any(|k| l.starts_with(&format!("{k} ="))))
        .map(|l| format!("{l}\n"))
        .collect()
}

fn load(text: &str, sets: &[&str]) -> Result<Scenario, scenario::ConfigError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml_str(text, "test", &sets)
}

#[track_caller]
fn close(actual: f64, expected: f64) {
    assert!(
        (actual - expected).abs() <= 1e-9 * expected.abs(),
        "{actual} != {expected}"
    );
}

/// n = 6, dt = 1 ms, D = 6 m: γ = k_P = 1.4/(7·1 ms) = 200, k_I = 80, k1 = 150, k3 = 300,
/// k_pos = 0.57/((2·36·5 + 20)·1 ms) = 1.5, k_anc = 30 — the default's hand-tuned set —
/// and k2 = 0.75/(λmax·dt) with the start's λmax = 72.697 (`swarm check`; weights
/// without obstacles).
#[test]
fn derived_gains_follow_the_rules_and_meet_the_default_set() {
    let s = load(&default_without_gains(), &[]).unwrap();
    assert_eq!(s.estimator.gains, GainsMode::Auto);
    close(s.consensus.gamma, 200.0);
    close(s.consensus.k_p, 200.0);
    close(s.consensus.k_i, 80.0);
    close(s.estimator.projected.k1, 150.0);
    close(s.estimator.projected.k3, 300.0);
    close(s.estimator.position_gain, 1.5);
    close(s.estimator.anchor_gain, 30.0);
    let k2 = s.estimator.projected.k2;
    assert!((k2 - 0.75 / (72.697 * 1e-3)).abs() < 1e-3, "k2 = {k2}");
    // The paper's table is not derived: the config's stays.
    assert_eq!(
        (
            s.estimator.paper.k1,
            s.estimator.paper.k2,
            s.estimator.paper.k3
        ),
        (60.0, 5.0, 150.0)
    );
}

/// At 200 Hz every rate-bound gain scales with the step: γ = 1.4/(7·5 ms) = 40.
#[test]
fn derived_gains_follow_the_agent_rate() {
    let s = load(&default_without_gains(), &["rates.agent_hz=200"]).unwrap();
    close(s.consensus.gamma, 40.0);
    close(s.estimator.projected.k1, 30.0);
    close(s.estimator.position_gain, 0.3);
    assert!((s.estimator.projected.k2 - 0.75 / (72.697 * 5e-3)).abs() < 1e-3);
}

#[test]
fn a_given_gain_is_kept_and_the_others_derived() {
    let s = load(&default_without_gains(), &["consensus.k_p=150"]).unwrap();
    close(s.consensus.k_p, 150.0);
    close(s.consensus.gamma, 200.0);
    // The shipped config gives all of them: nothing is derived.
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    );
    let shipped = load(&std::fs::read_to_string(path).unwrap(), &[]).unwrap();
    assert_eq!(shipped.estimator.projected.k2, 10.0);
}

#[test]
fn explicit_gains_take_the_fixed_defaults() {
    let s = load(&default_without_gains(), &["estimator.gains=\"explicit\""]).unwrap();
    assert_eq!(s.consensus, scenario::Consensus::default());
    assert_eq!(
        s.estimator.projected,
        scenario::Estimator::default().projected
    );
    let err = load(&default_without_gains(), &["estimator.gains=\"manual\""]).unwrap_err();
    assert!(err.to_string().contains("estimator.gains"), "{err}");
}

/// Twelve robots (a 3 × 2 × 2 lattice of 3.2 m): the default scenario's hand-tuned
/// consensus gains break their explicit step ((200 + 200·12)·1 ms = 2.6 > 2); the derived
/// ones keep it at 1.4 and the position estimator's at 0.57.
#[test]
fn twelve_robots_with_derived_gains_pass_where_the_tuned_six_robot_gains_fail() {
    let mut positions = Vec::new();
    for x in [-3.2, 0.0, 3.2] {
        for y in [-1.6, 1.6] {
            for z in [2.0, 5.2] {
                positions.push(format!("[{x}, {y}, {z}]"));
            }
        }
    }
    let set = format!("agents.positions=[{}]", positions.join(", "));
    let shipped_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    );
    let shipped = std::fs::read_to_string(shipped_path).unwrap();
    let err = load(&shipped, &[&set, "operators=[]"]).unwrap_err();
    assert!(err.to_string().starts_with("consensus.k_p = 200"), "{err}");
    let s = load(&default_without_gains(), &[&set, "operators=[]"]).unwrap();
    let dt = 1e-3;
    close((s.consensus.gamma + 12.0 * s.consensus.k_p) * dt, 1.4);
    let position_step =
        (2.0 * s.estimator.position_gain * 36.0 * 11.0 + s.estimator.anchor_gain) * dt;
    close(position_step, 0.57);
}
