//! The run's state encoding as the scenario decides it: which channels go, how many bytes,
//! and the membership timeout that the heartbeat window and the age unit lengthen,
//! against the figures computed by hand (docs/reference/wire.md).

use scenario::Scenario;

fn config(name: &str) -> String {
    let path = format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

fn load(name: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml_str(&config(name), "test", &sets).unwrap()
}

const RADIO: [&str; 5] = [
    "comms.rate_hz=100",
    "comms.loss=0.1",
    "comms.burst=3",
    "comms.delay=0.02",
    "comms.jitter=0.01",
];

#[track_caller]
fn close(actual: f64, expected: f64) {
    assert!((actual - expected).abs() <= 1e-9, "{actual} != {expected}");
}

#[test]
fn six_robots_send_every_heartbeat_and_keep_the_ideal_timeout() {
    let s = load("paper-six-quadrotors.toml", &[]);
    // 56 head + 2 anchors of 7 + 22 f16 and 9 f32 channels + own age + 6 ages.
    assert_eq!(s.state_message_bytes(), 56 + 14 + 88 + 72 + 1 + 6);
    let codec = s.state_codec();
    assert_eq!(codec.heartbeat_cycle(), 1);
    assert_eq!(codec.beat_unit_ticks, 1);
    close(s.member_timeout_s(), messages::MEMBER_TIMEOUT_S);
    // The paper's estimator leaves the projected channels out.
    let paper = load("paper-six-quadrotors.toml", &["estimator.mode=\"paper\""]);
    assert_eq!(paper.state_message_bytes(), 56 + 14 + 76 + 1 + 6);
    // Team steering adds its four channels.
    let team = load(
        "paper-six-quadrotors.toml",
        &["controller.steering=\"team\""],
    );
    assert_eq!(team.state_message_bytes(), 56 + 14 + 104 + 72 + 1 + 6);
    // The anchor unit spans 1.25 sensing ranges in 32 767 steps.
    let unit = codec.anchor_unit_m;
    close(unit, 1.25 * s.weights.sensing_range / 32767.0);
}

#[test]
fn team_steering_fits_the_budget_at_48_robots() {
    let team = load("lattice-48.toml", &["controller.steering=\"team\""]);
    // 56 + 14 + 104 + 72 + 1 = 247 bytes before the window: 9 heartbeats fill 256.
    assert_eq!(team.state_message_bytes(), 256);
    assert_eq!(team.state_codec().heartbeats_per_message(2), 9);
}

#[test]
fn a_large_team_waits_for_its_turn_in_the_window_and_counts_ages_coarser() {
    let s = load("lattice-48.toml", &[]);
    assert_eq!(s.state_message_bytes(), 256);
    let codec = s.state_codec();
    // 256 - (56 + 14 + 160 + 1) = 25 heartbeats per special-agent message: 2 broadcasts
    // carry 48 robots; the timeout 0.15 + 47 * 1 ms = 0.197 s is 197 steps, so 2-step
    // units, plus one unit a hop.
    assert_eq!(codec.heartbeats_per_message(2), 25);
    assert_eq!(codec.heartbeat_cycle(), 2);
    assert_eq!(codec.beat_unit_ticks, 2);
    close(s.member_timeout_s(), 0.197 + 47.0 * 0.002);

    // On the radio: a hop's latency 10 + 20 + 10 ms + 3 bursts of a 10 ms period = 0.13 s,
    // and 1 period of turn, over 47 hops.
    let radio = load("lattice-48.toml", &RADIO);
    let timeout: f64 = 0.15 + 47.0 * (0.13 + 0.01);
    let unit = (timeout / 0.001 / 190.0).ceil();
    assert_eq!(radio.state_codec().beat_unit_ticks, unit as u64);
    close(radio.member_timeout_s(), timeout + 47.0 * unit * 0.001);
}
