//! `estimator.gains = "auto"`: the derived gains against the rules computed by hand, given
//! keys kept, the fixed defaults under "explicit", and a team the fixed gains refuse.

use scenario::{GainsMode, PositionScaling, Scenario};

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

/// n = 6, dt = 1 ms, D = 6 m: γ = k_P = 1.4/(7·1 ms) = 200, k1 = 150, k3 = 300 — the
/// default's hand-tuned set — k_I = 0.7·k_P = 140 (the shipped config keeps its
/// hand-tuned 80, the radio's ratio 0.4), k2 = 0.75/(λmax·dt) with the start's λmax =
/// 72.697 (`swarm check`; weights without obstacles), and the position estimator at
/// k_pos = 0.57/((2·36·5 + 20)·1 ms) = 1.5, k_anc = 30, without momentum, each agent's
/// range term scaled to its links.
#[test]
fn derived_gains_follow_the_rules_and_meet_the_default_set() {
    let s = load(&default_without_gains(), &[]).unwrap();
    assert_eq!(s.estimator.gains, GainsMode::Auto);
    close(s.consensus.gamma, 200.0);
    close(s.consensus.k_p, 200.0);
    close(s.consensus.k_i, 140.0);
    close(s.estimator.projected.k1, 150.0);
    close(s.estimator.projected.k3, 300.0);
    close(s.estimator.position_gain, 1.5);
    close(s.estimator.anchor_gain, 30.0);
    assert_eq!(s.estimator.position_momentum, 0.0);
    assert_eq!(s.estimator.position_scaling, PositionScaling::Local);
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

/// A given position momentum keeps the derived gains' stiff step (k_pos 1.5 over 1 − β);
/// a given position or anchor gain keeps its plain meaning (no momentum unless given).
#[test]
fn a_given_position_gain_runs_without_momentum() {
    let s = load(&default_without_gains(), &["estimator.position_gain=1.2"]).unwrap();
    close(s.estimator.position_gain, 1.2);
    close(s.estimator.anchor_gain, 30.0);
    assert_eq!(s.estimator.position_momentum, 0.0);
    let s = load(&default_without_gains(), &["estimator.anchor_gain=20"]).unwrap();
    close(s.estimator.position_gain, 1.5);
    assert_eq!(s.estimator.position_momentum, 0.0);
    let s = load(
        &default_without_gains(),
        &["estimator.position_momentum=0.5"],
    )
    .unwrap();
    close(s.estimator.position_gain, 1.5 / 0.5);
    close(s.estimator.anchor_gain, 30.0 / 0.5);
    // The shipped config gives its gains: no momentum, but the scaling is derived; the
    // explicit set derives neither.
    let given = load(&shipped(), &[]).unwrap();
    assert_eq!(given.estimator.position_momentum, 0.0);
    assert_eq!(given.estimator.position_scaling, PositionScaling::Local);
    let uniform = load(
        &default_without_gains(),
        &["estimator.position_scaling=\"uniform\""],
    )
    .unwrap();
    assert_eq!(uniform.estimator.position_scaling, PositionScaling::Uniform);
    let explicit = load(&shipped(), &["estimator.gains=\"explicit\""]).unwrap();
    assert_eq!(
        explicit.estimator.position_scaling,
        PositionScaling::Uniform
    );
    let err = load(&default_without_gains(), &["estimator.position_momentum=1"]).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("estimator.position_momentum = 1"),
        "{err}"
    );
}

#[test]
fn a_given_gain_is_kept_and_the_others_derived() {
    let s = load(&default_without_gains(), &["consensus.k_p=150"]).unwrap();
    close(s.consensus.k_p, 150.0);
    close(s.consensus.gamma, 200.0);
    // The shipped config gives all of them but k2: only k2 is derived.
    let shipped = load(&shipped(), &[]).unwrap();
    assert_eq!(shipped.estimator.projected.k1, 150.0);
    assert_eq!(shipped.consensus.gamma, 200.0);
    let k2 = shipped.estimator.projected.k2;
    assert!((k2 - 0.75 / (72.697 * 1e-3)).abs() < 1e-3, "k2 = {k2}");
}

fn shipped() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    );
    std::fs::read_to_string(path).unwrap()
}

const RADIO: [&str; 5] = [
    "comms.rate_hz=100",
    "comms.loss=0.1",
    "comms.burst=3",
    "comms.delay=0.02",
    "comms.jitter=0.01",
];

/// On a radio whose states are up to h = 10 ms (period) + 20 ms (delay) + 10 ms (jitter)
/// old, k2 = 1.2/(λmax·h) and no momentum, and k_I = 0.4·k_P; the consensus's other gains
/// keep their agent-step gains.
#[test]
fn over_a_radio_k2_is_set_by_the_coupling_bound_without_momentum() {
    let ideal = load(&default_without_gains(), &[]).unwrap();
    let radio = load(&default_without_gains(), &RADIO).unwrap();
    let k2 = radio.estimator.projected.k2;
    assert!((k2 - 1.2 / (72.697 * 0.04)).abs() < 1e-3, "k2 = {k2}");
    assert_eq!(radio.estimator.projected.momentum, 0.0);
    // The consensus keeps its proportional gains; its integral takes the radio's ratio.
    assert_eq!(radio.consensus.gamma, ideal.consensus.gamma);
    assert_eq!(radio.consensus.k_p, ideal.consensus.k_p);
    close(radio.consensus.k_i, 80.0);
    // The position estimator, whose neighbour terms arrive late, runs without the local
    // scaling.
    close(radio.estimator.position_gain, 1.5);
    assert_eq!(radio.estimator.position_momentum, 0.0);
    assert_eq!(radio.estimator.position_scaling, PositionScaling::Uniform);
    assert_eq!(radio.estimator.projected.k1, ideal.estimator.projected.k1);
    // A [comms] table that changes nothing is the ideal channel: the same gains.
    let same = load(
        &default_without_gains(),
        &["comms.loss=0", "comms.rate_hz=1000"],
    )
    .unwrap();
    assert!(same.channel().is_ideal());
    assert_eq!(same.estimator, ideal.estimator);
    assert_eq!(same.member_timeout_s(), messages::MEMBER_TIMEOUT_S);
    assert_eq!(same.state_max_age_s(), messages::STATE_MAX_AGE_S);
}

/// A given k2 that the radio's late states make unstable (k2·λmax·h ≥ 1.5) is refused,
/// naming the key and the channel; lowered under the bound it is kept.
#[test]
fn a_given_k2_too_fast_for_the_radio_is_refused() {
    let mut sets = RADIO.to_vec();
    sets.push("estimator.projected.k2=10");
    let start = |sets: &[&str]| {
        let s = load(&shipped(), sets)?;
        scenario::start_report(&s, &rigidity::weights::NoObstacles).map(|_| s)
    };
    let err = start(&sets).unwrap_err().to_string();
    assert!(err.contains("estimator.projected.k2 = 10"), "{err}");
    assert!(err.contains("too fast for the radio"), "{err}");
    assert!(err.contains("h = 0.0400 s"), "{err}");
    sets.pop();
    sets.push("estimator.projected.k2=0.4");
    let kept = start(&sets).unwrap();
    assert_eq!(kept.estimator.projected.k2, 0.4);
    assert_eq!(kept.estimator.projected.momentum, 0.0);
}

#[test]
fn bad_comms_values_are_refused_naming_the_key() {
    for (set, key) in [
        ("comms.rate_hz=300", "comms.rate_hz = 300"),
        ("comms.rate_hz=0", "comms.rate_hz = 0"),
        ("comms.loss=1.0", "comms.loss = 1"),
        ("comms.loss=-0.1", "comms.loss = -0.1"),
        ("comms.burst=0.5", "comms.burst = 0.5"),
        ("comms.delay=-0.01", "comms.delay = -0.01"),
        ("comms.jitter=2", "comms.jitter = 2"),
        ("comms.range=0", "comms.range = 0"),
        ("comms.rate=100", "rate"),
    ] {
        let err = load(&shipped(), &[set]).unwrap_err().to_string();
        assert!(err.contains(key), "{set}: {err}");
    }
    // Losses of 60 % come in runs of at least 1.5 messages on average.
    let err = load(&shipped(), &["comms.loss=0.6"])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("comms.burst = 1") && err.contains("1.500"),
        "{err}"
    );
    assert!(load(&shipped(), &["comms.loss=0.6", "comms.burst=1.5"]).is_ok());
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
    let position_step = (1.0 - s.estimator.position_momentum)
        * (2.0 * s.estimator.position_gain * 36.0 * 11.0 + s.estimator.anchor_gain)
        * dt;
    close(position_step, 0.57);
}
