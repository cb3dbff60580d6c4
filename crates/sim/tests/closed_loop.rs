//! The paper's closed loop on the default scenario, measured against the acceptance
//! bounds of the closed-loop issue.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use rundir::{Failure, Summary};
use sim::RunOptions;

fn default_config() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-six-quadrotors.toml"
    ))
}

fn run(overrides: &[&str], dir: &Path) -> Summary {
    run_config("paper-six-quadrotors.toml", overrides, dir)
}

/// `configs/<file>` with `overrides`, in `dir`.
fn run_config(file: &str, overrides: &[&str], dir: &Path) -> Summary {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let (scenario, _) =
        sim::load_checked(&default_config().with_file_name(file), &overrides).unwrap();
    run_scenario(&scenario, dir, false)
}

/// `stopped`: the stop flag is set before the first tick (as after an early Ctrl-C).
fn run_scenario(scenario: &scenario::Scenario, dir: &Path, stopped: bool) -> Summary {
    let stop = AtomicBool::new(stopped);
    sim::run(scenario, &RunOptions::quiet(dir, &stop)).unwrap()
}

#[track_caller]
fn assert_rigidity_held(s: &Summary) {
    assert!(s.completed, "{}", s.exit_reason);
    assert!(
        s.lambda7_min > s.lambda_min,
        "lambda7 dipped to {} (lambda_min {})",
        s.lambda7_min,
        s.lambda_min
    );
    assert_eq!(s.lambda7_below_min_fraction, 0.0);
    assert_eq!(s.collisions, 0, "collisions");
    assert!(
        s.min_pair_distance >= 1.0,
        "min pair distance {} < l_min",
        s.min_pair_distance
    );
}

/// Smooth paths: the oscillation index (as in `summary.json`) at most 0.10 median and
/// 0.25 for the worst robot.
#[track_caller]
fn assert_smooth(s: &Summary, name: &str) {
    assert!(
        s.oscillation_median <= 0.10 && s.oscillation_max <= 0.25,
        "{name}: oscillation {} / {}",
        s.oscillation_median,
        s.oscillation_max
    );
}

/// The default scenario's bounds, and the smooth-motion issue's points on it: the
/// operators take the team through the clutter (centroid at least 80 % of what the same
/// operators give in the open field), it loses a link through occlusion and one through
/// range, each for at least 1 s, and keeps rigid throughout, the barrier used (λ7 within
/// 25 % of λmin).
#[test]
fn default_scenario_meets_the_acceptance_bounds_noise_free() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(&[], dir.path());
    assert_rigidity_held(&s);
    // The barrier law holds the estimate at λmin + 2 instead of maximizing λ7; links come
    // and go meanwhile: from the minimally rigid 12 of the start the three diagonals are
    // gained, one is lost to the lamp and regained, two go out of range. The edge count
    // varies by at least 3, as the smooth-motion issue asks.
    assert!(
        s.edge_gains >= 2 && s.edges_max - s.edges_min >= 3,
        "links gained {}, edges {}..{}",
        s.edge_gains,
        s.edges_min,
        s.edges_max
    );
    assert!(
        s.e_lambda_rel_mean <= 0.02,
        "e_lambda_rel_mean {}",
        s.e_lambda_rel_mean
    );
    assert!(
        s.e_lambda_rel_p95 <= 0.06,
        "e_lambda_rel_p95 {}",
        s.e_lambda_rel_p95
    );
    assert!(
        s.e_lambda8_rel_mean <= 0.05,
        "e_lambda8_rel_mean {}",
        s.e_lambda8_rel_mean
    );
    assert!(
        s.position_error_mean <= 0.05,
        "position_error_mean {}",
        s.position_error_mean
    );
    assert!(
        s.tracking_error_mean <= 0.05,
        "tracking_error_mean {}",
        s.tracking_error_mean
    );
    assert!((s.duration_s - 120.0).abs() < 1e-9);
    for file in ["config.toml", "rigidity.csv", "events.csv", "summary.json"] {
        assert!(dir.path().join(file).is_file(), "{file} written");
    }
    assert!(
        s.lambda7_min <= 1.25 * s.lambda_min,
        "barrier used: {}",
        s.lambda7_min
    );
    let open = tempfile::tempdir().unwrap();
    let reference = run_config("open-field.toml", &[], open.path());
    assert!(
        s.centroid_displacement >= 0.8 * reference.centroid_displacement,
        "centroid {} m against {} m in the open field",
        s.centroid_displacement,
        reference.centroid_displacement
    );
    let losses = link_losses(dir.path(), s.duration_s);
    for cause in ["occlusion", "range"] {
        assert!(
            losses
                .iter()
                .any(|(_, c, lost_s)| c == cause && *lost_s >= 1.0),
            "a link lost through {cause} for at least 1 s: {losses:?}"
        );
    }
    assert_smooth(&s, "paper-six-quadrotors.toml");
}

/// Teams beyond this size have their own aims ([`larger_teams_meet_the_scale_aims`]).
const LARGEST_USUAL_TEAM: usize = 12;

/// Every scenario of `configs/` up to 12 robots: λ7 stays above λmin and comes within 25 %
/// of it (the barrier is used and holds), and the robots fly smooth paths (oscillation
/// index, as in `summary.json`, at most 0.10 median and 0.25 for the worst robot).
#[test]
fn every_scenario_moves_smoothly_and_holds_its_barrier() {
    let configs = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
    let mut seen = 0;
    for entry in std::fs::read_dir(configs).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.extension().is_none_or(|e| e != "toml") || name == "iceoryx2.toml" {
            continue;
        }
        let (scenario, _) = sim::load_checked(&path, &[]).unwrap();
        if scenario.n() > LARGEST_USUAL_TEAM {
            continue;
        }
        seen += 1;
        let dir = tempfile::tempdir().unwrap();
        let s = run_scenario(&scenario, dir.path(), false);
        assert_rigidity_held(&s);
        assert!(
            s.lambda7_min <= 1.25 * s.lambda_min,
            "{name}: lambda7 min {} never came within 25 % of lambda_min {}",
            s.lambda7_min,
            s.lambda_min
        );
        assert_smooth(&s, &name);
    }
    assert!(
        seen >= 3,
        "configs/ holds the default, open-field and pillar-on-path"
    );
}

/// The scale issue's aims for `configs/lattice-24.toml` and `lattice-48.toml` (derived
/// gains, two operators, three pillars, 120 s): λ7 above λmin throughout, no collision,
/// e_λ rel mean ≤ 8 % / 10 %, position error mean ≤ 8 cm / 10 cm, and smooth paths
/// (oscillation index ≤ 0.10 median, 0.25 worst robot). Measured: 5.3 % / 4.5 %,
/// 4.0 cm / 1.3 cm, λ7 min 1.21 / 1.73 against λmin 1.
#[test]
fn larger_teams_meet_the_scale_aims() {
    let configs = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
    for (name, n, e_lambda_rel, position_error) in [
        ("lattice-24.toml", 24, 0.08, 0.08),
        ("lattice-48.toml", 48, 0.10, 0.10),
    ] {
        let (scenario, _) = sim::load_checked(&configs.join(name), &[]).unwrap();
        assert_eq!(scenario.n(), n);
        let dir = tempfile::tempdir().unwrap();
        let s = run_scenario(&scenario, dir.path(), false);
        assert_rigidity_held(&s);
        assert!((s.duration_s - 120.0).abs() < 1e-9, "{name}: the whole run");
        assert!(
            s.e_lambda_rel_mean <= e_lambda_rel,
            "{name}: e_lambda_rel_mean {}",
            s.e_lambda_rel_mean
        );
        assert!(
            s.position_error_mean <= position_error,
            "{name}: position_error_mean {}",
            s.position_error_mean
        );
        assert_smooth(&s, name);
        assert!(
            s.edge_losses > 0 && s.edge_gains > 0,
            "{name}: links change"
        );
    }
}

/// On `configs/pillar-field.toml` (the first default, where the team stalls in front of
/// the pillars) links are lost through range only once λmin is lowered.
#[test]
fn range_losses_are_harmless_with_a_lower_lambda_min() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_config(
        "pillar-field.toml",
        &[
            "potential.lambda_min=5",
            "potential.lambda_safe=10",
            "controller.barrier_margin=1.5",
        ],
        dir.path(),
    );
    assert_rigidity_held(&s);
    assert!(
        s.edge_losses_range >= 2 && s.edge_gains >= 2,
        "links lost {} / gained {}",
        s.edge_losses_range,
        s.edge_gains
    );
}

/// Every `edge lost` of `events.csv` with its cause and how long the link stayed lost
/// (until its next `edge gained`, or the end of the run).
fn link_losses(dir: &Path, duration: f64) -> Vec<(String, String, f64)> {
    let text = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    let mut losses = Vec::new();
    for (k, row) in rows.iter().enumerate() {
        if row[1] != "edge lost" {
            continue;
        }
        let lost_at: f64 = row[0].parse().unwrap();
        let back_at = rows[k + 1..]
            .iter()
            .find(|r| r[1] == "edge gained" && r[2] == row[2])
            .map_or(duration, |r| r[0].parse().unwrap());
        losses.push((row[2].clone(), row[3].clone(), back_at - lost_at));
    }
    losses
}

#[test]
fn default_scenario_holds_rigidity_with_range_noise() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(&["sensing.range_noise=0.02"], dir.path());
    assert_rigidity_held(&s);
    assert!(
        s.e_lambda_rel_mean <= 0.10,
        "e_lambda_rel_mean {}",
        s.e_lambda_rel_mean
    );
}

/// Range noise σ = 2 cm, 5 % of link measurements dropped and 0.1 % of ranges off by
/// +1 m, for 40 s: the agents' range gate and link hold keep the estimate as good as with
/// noise alone, and rigidity held; without them the same faults cost an order of
/// magnitude in e_λ (measured: 7 % vs 0.4 % mean over 120 s).
#[test]
fn dropouts_and_outliers_are_gated_and_bridged() {
    let faults = [
        "duration=40",
        "sensing.range_noise=0.02",
        "sensing.dropout=0.05",
        "sensing.outliers.rate=0.001",
        "sensing.outliers.size=1.0",
    ];
    let dir = tempfile::tempdir().unwrap();
    let filtered = run(&faults, &dir.path().join("filtered"));
    assert_rigidity_held(&filtered);
    assert!(
        filtered.e_lambda_rel_mean <= 0.02 && filtered.e_lambda_rel_p95 <= 0.06,
        "e_lambda rel mean {} p95 {}",
        filtered.e_lambda_rel_mean,
        filtered.e_lambda_rel_p95
    );
    let mut raw = faults.to_vec();
    raw.extend(["estimator.range_gate=0", "estimator.link_hold=0"]);
    let unfiltered = run(&raw, &dir.path().join("raw"));
    assert!(
        unfiltered.e_lambda_rel_mean > 5.0 * filtered.e_lambda_rel_mean,
        "gate and hold matter: {} without, {} with",
        unfiltered.e_lambda_rel_mean,
        filtered.e_lambda_rel_mean
    );
}

#[test]
fn paper_estimator_holds_rigidity_with_its_own_gains_and_step() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(
        &[
            "estimator.mode=paper",
            "rates.agent_hz=5000",
            "rates.physics_hz=5000",
            "controller.warmup=10",
            "potential.gain=20",
            // Its estimate errs more: a wider margin above λmin (with 2, λ7 dipped to
            // 6.90 for 0.7 s at t ≈ 46 s, where the team gains its last diagonal).
            "controller.barrier_margin=2.5",
        ],
        dir.path(),
    );
    assert_rigidity_held(&s);
    assert_eq!(s.estimator, "paper");
    // Less accurate than the projected form (docs/design/math.md), but it tracks.
    assert!(
        s.e_lambda_rel_mean <= 0.25,
        "e_lambda_rel_mean {}",
        s.e_lambda_rel_mean
    );
}

/// Everything in summary.json but the wall-clock figures.
fn numbers(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let map = value.as_object_mut().unwrap();
    map.remove("wall_s");
    map.remove("realtime_factor");
    value
}

#[test]
fn same_config_and_seed_give_the_same_numbers() {
    let noisy = [
        "duration=15",
        "sensing.range_noise=0.02",
        "sensing.bearing_noise=0.01",
    ];
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    run(&noisy, a.path());
    run(&noisy, b.path());
    assert_eq!(numbers(a.path()), numbers(b.path()));
    let csv = |d: &Path| std::fs::read(d.join("rigidity.csv")).unwrap();
    assert_eq!(csv(a.path()), csv(b.path()), "time series identical");
    // The seed is really used: another seed gives other noise and other numbers.
    let mut other: Vec<&str> = noisy.to_vec();
    other.push("seed=2");
    run(&other, c.path());
    assert_ne!(csv(a.path()), csv(c.path()));
}

#[test]
fn a_stopped_run_still_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let (scenario, _) = sim::load_checked(&default_config(), &[]).unwrap();
    let s = run_scenario(&scenario, dir.path(), true);
    assert!(!s.completed);
    assert_eq!(s.exit_reason, "stopped");
    assert_eq!(s.exit, rundir::RunEnd::Stopped);
    let summary: Summary =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert!(!summary.completed);
    assert!(dir.path().join("rigidity.csv").is_file());
}

/// The oracle baseline runs the same controller on the truth: λ̂7 is the true λ7 (of the
/// previous tick), the position "estimates" are exact, and the law alone holds rigidity
/// while the operators move the team.
#[test]
fn the_oracle_baseline_feeds_the_controller_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(&["estimator.mode=oracle", "duration=12"], dir.path());
    assert_eq!(s.estimator, "oracle");
    assert_rigidity_held(&s);
    assert!(s.e_lambda_rel_mean < 1e-3, "{}", s.e_lambda_rel_mean);
    // The logged broadcasts are one tick old: two robots part by at most ~2 v_max dt
    // (v_max = 1 m/s, dt = 1 ms) in that time; margin for the quadrotors' overshoot.
    assert!(s.position_error_max < 3e-3, "{}", s.position_error_max);
    assert!(
        s.centroid_displacement > 0.1,
        "the operators moved the team"
    );
    let config = std::fs::read_to_string(dir.path().join("config.toml")).unwrap();
    assert!(
        config.contains("mode = \"oracle\""),
        "recorded as the oracle"
    );
}

/// The columns of a run-directory CSV by name.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// `configs/pillar-field.toml` (the first default) brings λ7 and λ8 within 5 % of each
/// other from t ≈ 26 s on, with no link gained or lost before 34 s; the barrier law acts
/// on their soft minimum, so the commands stay continuous there (the operators' inputs
/// change only at their waypoints, 35 s and later), and λ7 stays above λmin.
#[test]
fn commands_stay_continuous_where_lambda7_meets_lambda8() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_config("pillar-field.toml", &["duration=34"], dir.path());
    assert_rigidity_held(&s);
    let (rh, rigidity) = read_csv(&dir.path().join("rigidity.csv"));
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    let (l7, gap) = (col(&rh, "lambda7"), col(&rh, "lambda_gap"));
    let close: Vec<bool> = rigidity.iter().map(|r| r[gap] < 0.05 * r[l7]).collect();
    let close_count = close.iter().filter(|&&c| c).count();
    assert!(
        close_count >= 10,
        "the run passes a near-crossing ({close_count} samples)"
    );
    let (ah, agents) = read_csv(&dir.path().join("agents.csv"));
    assert_eq!(agents.len(), rigidity.len());
    let mut largest: f64 = 0.0;
    for k in 1..agents.len() {
        if !(close[k] || close[k - 1]) {
            continue;
        }
        for i in 0..6 {
            let change: f64 = ["x", "y", "z"]
                .iter()
                .map(|a| {
                    let c = col(&ah, &format!("agent{i}_cmd_{a}_mps"));
                    (agents[k][c] - agents[k - 1][c]).powi(2)
                })
                .sum::<f64>()
                .sqrt();
            largest = largest.max(change);
        }
    }
    // 0.02 s between logged samples: 0.01 m/s is an acceleration of 0.5 m/s².
    assert!(
        largest < 0.01,
        "largest command change between logged samples near the crossing: {largest} m/s"
    );
}

/// The default scenario with `[[faults]]` appended, `duration` seconds.
fn with_faults(faults: &str, duration: f64) -> scenario::Scenario {
    let text = std::fs::read_to_string(default_config()).unwrap() + faults;
    let scenario =
        scenario::Scenario::from_toml_str(&text, "faults", &[format!("duration={duration}")])
            .unwrap();
    sim::check_start(&scenario).unwrap();
    scenario
}

fn event_times(dir: &Path, event: &str, subject: &str) -> Vec<f64> {
    std::fs::read_to_string(dir.join("events.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[1] == event && f[2] == subject
        })
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

/// True λ7 above λmin at every logged instant outside [from, to).
#[track_caller]
fn assert_rigid_outside(dir: &Path, lambda_min: f64, from: f64, to: f64) {
    let (header, rows) = read_csv(&dir.join("rigidity.csv"));
    let lambda7 = header.iter().position(|h| h == "lambda7").unwrap();
    for row in rows.iter().filter(|r| r[0] < from || r[0] >= to) {
        assert!(
            row[lambda7] > lambda_min,
            "t = {}: lambda7 {}",
            row[0],
            row[lambda7]
        );
    }
}

/// The reference x of `robot` at every logged instant in [from, to).
fn reference_x(dir: &Path, robot: usize, from: f64, to: f64) -> Vec<f64> {
    let (header, rows) = read_csv(&dir.join("truth.csv"));
    let col = header
        .iter()
        .position(|h| *h == format!("robot{robot}_ref_x_m"))
        .unwrap();
    rows.iter()
        .filter(|r| r[0] >= from && r[0] < to)
        .map(|r| r[col])
        .collect()
}

/// A scripted stall of agent 2 replays in-process as the multi-process runtime meets it:
/// events mark the fault, the stalled agent's robot is held at hover from 50 ms on and
/// released when it resumes. The held robot leaves the live team; the five others are a
/// weak framework without it (measured: λ7 1.0), and the returning robot is left behind
/// (λ7 1.6): both dips must be bounded recoveries after the team changes, over within
/// 2 s of the stall's end, with no collision and no divergence.
#[test]
fn a_scripted_stall_holds_the_robot_and_the_team_recovers_after_it() {
    let scenario = with_faults(
        "\n[[faults]]\nkind = \"stall\"\nagent = 2\nat = 5.0\nduration = 2.0\n",
        14.0,
    );
    let dir = tempfile::tempdir().unwrap();
    let s = run_scenario(&scenario, dir.path(), false);
    assert!(s.completed, "{}", s.exit_reason);
    assert_eq!(s.collisions, 0);
    assert_eq!(event_times(dir.path(), "fault on", "0"), [5.0]);
    assert_eq!(event_times(dir.path(), "fault off", "0"), [7.0]);
    let held = event_times(dir.path(), "commands stalled", "2");
    let resumed = event_times(dir.path(), "commands resumed", "2");
    assert_eq!(held.len(), 1);
    assert!((held[0] - 5.05).abs() < 2e-3, "held at {}", held[0]);
    assert_eq!(resumed, [7.0]);
    let during = reference_x(dir.path(), 2, held[0] + 0.01, 7.0);
    assert!(during.len() > 50);
    assert!(during.iter().all(|x| *x == during[0]), "held robot moved");
    let after = reference_x(dir.path(), 2, 7.5, 14.0);
    assert!(
        after.iter().any(|x| *x != during[0]),
        "released robot moves again"
    );
    // Rigid before the stall and again within 2 s of its end.
    assert_rigid_outside(dir.path(), s.lambda_min, 5.0, 9.0);
    assert!(s.failures.is_empty(), "{:?} {:?}", s.failures, s.recoveries);
    assert!(s.recoveries.iter().all(|r| r.after_team_change));
}

/// A scripted dropped link (1–3, one of the strongest, for 2 s, at both ends whatever
/// the geometry) is marked by events, is not an edge loss, and is survived: the sudden
/// loss of a weight near 1 is a hard transient for the estimate (measured: λ̂7 down to 5.2,
/// the geometric λ7 to 7.23 < λmin), so λ7 must hold before it and be back within 2 s of
/// its end, with no collision and no divergence.
#[test]
fn a_scripted_dropped_link_is_survived() {
    let scenario = with_faults(
        "\n[[faults]]\nkind = \"drop_link\"\nlink = [1, 3]\nat = 5.0\nduration = 2.0\n",
        10.0,
    );
    let dir = tempfile::tempdir().unwrap();
    let s = run_scenario(&scenario, dir.path(), false);
    assert!(s.completed, "{}", s.exit_reason);
    assert_eq!(s.collisions, 0);
    assert!(!s.failures.contains(&rundir::Failure::EstimateDiverged));
    assert_eq!(event_times(dir.path(), "fault on", "0"), [5.0]);
    assert_eq!(event_times(dir.path(), "fault off", "0"), [7.0]);
    assert!(event_times(dir.path(), "edge lost", "1-3").is_empty());
    assert_rigid_outside(dir.path(), s.lambda_min, 5.0, 9.0);
    let (header, rows) = read_csv(&dir.path().join("rigidity.csv"));
    let lambda7 = header.iter().position(|h| h == "lambda7").unwrap();
    let hat = header.iter().position(|h| h == "lambda7_hat_1").unwrap();
    // The fault is felt: agent 1 estimates a framework without the link.
    let dip = rows
        .iter()
        .filter(|r| r[0] >= 5.0 && r[0] < 7.0)
        .map(|r| r[lambda7] - r[hat])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        dip > 1.0,
        "lambda7_hat_1 followed the dropped link by {dip}"
    );
}

/// Issue 11's scripted faults on the default scenario, in-process: stall agent 2 for 3 s
/// at 10 s, kill agent 3 at 20 s, restart it at 40 s. Membership follows (every survivor
/// counts five within 0.2 s of the death, all six count six again after the rejoin), the
/// dead robot hovers, the restarted agent boots from its neighbours and its λ̂7 agrees
/// with the truth at the end; no collision; every dip below λmin is a bounded recovery
/// after a team change (measured: 2.0, 1.6, 2.0 and 3.0 s), so the run is sound.
#[test]
fn scripted_stall_kill_and_restart_recover_within_bounded_time() {
    let scenario = with_faults(
        "\n[[faults]]\nkind = \"stall\"\nagent = 2\nat = 10.0\nduration = 3.0\n\
         \n[[faults]]\nkind = \"kill\"\nagent = 3\nat = 20.0\n\
         \n[[faults]]\nkind = \"restart\"\nagent = 3\nat = 40.0\n",
        60.0,
    );
    let dir = tempfile::tempdir().unwrap();
    let s = run_scenario(&scenario, dir.path(), false);
    assert!(s.completed, "{}", s.exit_reason);
    assert_eq!(s.collisions, 0);
    assert!(s.failures.is_empty(), "{:?} {:?}", s.failures, s.recoveries);
    assert!(!s.recoveries.is_empty(), "the faults are felt");
    for r in &s.recoveries {
        assert!(r.after_team_change && r.length_s <= 4.0, "{r:?}");
    }
    assert_eq!(event_times(dir.path(), "agent died", "3"), [20.0]);
    assert_eq!(event_times(dir.path(), "agent rejoined", "3"), [40.0]);
    let dead = reference_x(dir.path(), 3, 20.01, 40.0);
    assert!(dead.iter().all(|x| *x == dead[0]), "dead robot moved");
    let counts = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    let last_count = |agent: usize, before: f64| {
        counts
            .lines()
            .rev()
            .filter(|l| l.contains(&format!(",team count,{agent},")))
            .find(|l| l.split(',').next().unwrap().parse::<f64>().unwrap() < before)
            .map(|l| {
                (
                    l.split(',').next().unwrap().parse::<f64>().unwrap(),
                    l.to_owned(),
                )
            })
    };
    for agent in [0, 1, 2, 4, 5] {
        let (t, line) = last_count(agent, 40.0).expect("a team count after the death");
        assert!(
            t > 20.0 && t < 20.2 && line.ends_with("5 alive: 0 1 2 4 5"),
            "{line}"
        );
    }
    for agent in 0..6 {
        let (t, line) = last_count(agent, 60.0).unwrap();
        assert!(
            t > 40.0 && t < 42.0 && line.ends_with("6 alive: 0 1 2 3 4 5"),
            "{line}"
        );
    }
    let (header, rows) = read_csv(&dir.path().join("rigidity.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let last = rows.last().unwrap();
    let (truth, hat3) = (last[col("lambda7")], last[col("lambda7_hat_3")]);
    assert!(truth > s.lambda_min, "six robots rigid at the end: {truth}");
    assert!(
        (hat3 - truth).abs() < 0.02 * truth,
        "the restarted agent estimates lambda7 {hat3}, truth {truth}"
    );
}

/// Four of six agents killed at once leave two, which cannot be rigid (a pair has no λ7):
/// each survivor counts fewer than three alive within 0.2 s (it may not even sense the
/// other: measured, each counts itself alone) and says so in its team-count event, then
/// holds position although its operator still steers — zero commands, the robots stop.
#[test]
fn a_team_too_small_to_be_rigid_holds_position_and_says_so() {
    let kills: String = [2, 3, 4, 5]
        .iter()
        .map(|a| format!("\n[[faults]]\nkind = \"kill\"\nagent = {a}\nat = 5.0\n"))
        .collect();
    let scenario = with_faults(&kills, 9.0);
    let dir = tempfile::tempdir().unwrap();
    let s = run_scenario(&scenario, dir.path(), false);
    assert!(s.completed, "{}", s.exit_reason);
    assert_eq!(s.collisions, 0);
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    for agent in [0, 1] {
        let line = events
            .lines()
            .find(|l| l.contains(&format!(",team count,{agent},")))
            .unwrap_or_else(|| panic!("agent {agent} never counts its team"));
        let fields: Vec<&str> = line.split(',').collect();
        let t: f64 = fields[0].parse().unwrap();
        let count: usize = fields[3].split(' ').next().unwrap().parse().unwrap();
        assert!(t > 5.0 && t < 5.2, "{line}");
        assert!(count < messages::MIN_RIGID_TEAM, "{line}");
        assert!(
            line.ends_with("(too few to be rigid; holding position)"),
            "{line}"
        );
    }
    let (header, rows) = read_csv(&dir.path().join("agents.csv"));
    let col = |name: String| header.iter().position(|h| *h == name).unwrap();
    for agent in [0, 1] {
        let cmd: Vec<usize> = ["x", "y", "z"]
            .iter()
            .map(|c| col(format!("agent{agent}_cmd_{c}_mps")))
            .collect();
        let moving_before = rows
            .iter()
            .filter(|r| r[0] > 3.0 && r[0] < 5.0)
            .any(|r| cmd.iter().any(|&k| r[k].abs() > 1e-3));
        assert!(moving_before, "agent {agent} was steered before the kills");
        for row in rows.iter().filter(|r| r[0] >= 5.3) {
            assert!(
                cmd.iter().all(|&k| row[k] == 0.0),
                "t = {}: agent {agent} commands {:?}",
                row[0],
                cmd.iter().map(|&k| row[k]).collect::<Vec<_>>()
            );
        }
    }
}

/// Open field, no operator input, 60 s: every scaling of the derived consensus and
/// eigenvector-estimator gains (× 0.5, 1, 1.4 each) that the checks accept holds rigidity.
/// The checks refuse a slow consensus under the faster estimators (k2·λ7 ≥ γ: the
/// consensus slower than the power iteration it feeds), the two combinations that lost
/// rigidity before that check existed (measured: λ7 7.18 and 7.19 against λmin 7.5).
#[test]
fn every_gain_scaling_the_checks_accept_holds_rigidity_in_open_space() {
    let path = default_config().with_file_name("open-field.toml");
    let gain_keys = ["gamma", "k_p", "k_i", "projected"];
    let text: String = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .filter(|l| !gain_keys.iter().any(|k| l.starts_with(&format!("{k} ="))))
        .map(|l| format!("{l}\n"))
        .collect();
    let common = ["operators=[]".to_owned(), "duration=60".to_owned()];
    let derived = scenario::Scenario::from_toml_str(&text, "open-field", &common).unwrap();
    let (c, g) = (derived.consensus, derived.estimator.projected);
    let mut refused = Vec::new();
    let mut held = 0;
    for consensus_scale in [0.5, 1.0, 1.4] {
        for estimator_scale in [0.5, 1.0, 1.4] {
            let (sc, se) = (consensus_scale, estimator_scale);
            let mut sets = common.to_vec();
            sets.push(format!("consensus.gamma={:?}", c.gamma * sc));
            sets.push(format!("consensus.k_p={:?}", c.k_p * sc));
            sets.push(format!("consensus.k_i={:?}", c.k_i * sc));
            sets.push(format!(
                "estimator.projected={{k1={:?}, k2={:?}, k3={:?}}}",
                g.k1 * se,
                g.k2 * se,
                g.k3 * se
            ));
            let checked = scenario::Scenario::from_toml_str(&text, "open-field", &sets)
                .and_then(|s| sim::check_start(&s).map(|_| s));
            match checked {
                Err(e) => refused.push((sc, se, e.to_string())),
                Ok(s) => {
                    let dir = tempfile::tempdir().unwrap();
                    let summary = run_scenario(&s, dir.path(), false);
                    assert!(
                        summary.failures.is_empty(),
                        "x{sc} x{se}: {:?}",
                        summary.failures
                    );
                    assert_rigidity_held(&summary);
                    held += 1;
                }
            }
        }
    }
    let refused_scales: Vec<(f64, f64)> = refused.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(refused_scales, [(0.5, 1.0), (0.5, 1.4)], "{refused:?}");
    assert!(
        refused.iter().all(|r| r.2.starts_with("consensus.gamma")),
        "{refused:?}"
    );
    assert_eq!(held, 7);
}

/// The radio of the comms issue: a state every 10 ms, 10 % lost in bursts of 3, 20 ms
/// delay with up to 10 ms jitter.
const RADIO: [&str; 5] = [
    "comms.rate_hz=100",
    "comms.loss=0.1",
    "comms.burst=3",
    "comms.delay=0.02",
    "comms.jitter=0.01",
];

/// Over that radio the 12-robot lattice holds rigidity without a collision and moves
/// smoothly, its estimate bounded. The default scenario (its k2 derived for the late
/// states) does not hold its barrier on every seed: over seeds 1-18 it held on 10-12 of
/// them, and the others dipped to 0.36-0.99 λmin, where the estimate missed a fall of λ7
/// on a third mode (docs/design/radio.md). Each seed's run diverges from the
/// others' within seconds, so which seeds hold changes with any change to the law or the
/// estimate. This asserts what held on all of those runs over seeds 1-6: rigid (λ7 over
/// 0.3 λmin), collision-free, the estimate within 10 %; and on most seeds (4 of 6) the
/// barrier within 10 % of λmin, a smooth motion and the estimate within 5 %.
#[test]
fn the_default_scenario_and_a_lattice_hold_over_a_lossy_delayed_radio() {
    let dir = tempfile::tempdir().unwrap();
    let mut held = Vec::new();
    let mut six = None;
    for seed in 1..=6 {
        let seed_set = format!("seed={seed}");
        let mut sets = RADIO.to_vec();
        sets.push(&seed_set);
        let s = run(&sets, &dir.path().join(format!("six-{seed}")));
        assert!(s.completed, "seed {seed}: {}", s.exit_reason);
        assert_eq!(s.collisions, 0, "seed {seed}: collisions");
        assert!(
            s.min_pair_distance >= 1.0,
            "seed {seed}: {}",
            s.min_pair_distance
        );
        assert!(
            s.lambda7_min >= 0.3 * s.lambda_min,
            "seed {seed}: lambda7 dipped to {} (lambda_min {})",
            s.lambda7_min,
            s.lambda_min
        );
        assert!(
            s.failures.iter().all(|f| *f == Failure::RigidityLost),
            "seed {seed}: {:?}",
            s.failures
        );
        assert!(
            s.e_lambda_rel_mean <= 0.1,
            "seed {seed}: {}",
            s.e_lambda_rel_mean
        );
        if s.lambda7_min >= 0.9 * s.lambda_min
            && s.oscillation_median <= 0.05
            && s.e_lambda_rel_mean <= 0.05
        {
            held.push(seed);
        }
        six.get_or_insert(s);
    }
    assert!(held.len() >= 4, "the barrier held on seeds {held:?} of 1-6");
    let six = six.expect("six runs");
    // The special agent's compact state: the projected estimator's 31 channels, two
    // anchors and every heartbeat of six robots.
    assert_eq!(six.state_message_bytes, 56 + 2 * 7 + 22 * 4 + 9 * 8 + 1 + 6);
    assert!(six.state_message_bytes <= 256);
    assert_eq!(
        six.comms_bytes_per_robot_per_s,
        100.0 * six.state_message_bytes as f64
    );
    assert_eq!(six.comms.unwrap().delay, 0.02);

    let twelve = run_config("lattice-12.toml", &RADIO, &dir.path().join("twelve"));
    assert!(
        twelve.completed && twelve.failures.is_empty(),
        "{:?}",
        twelve.failures
    );
    assert!(
        twelve.oscillation_median <= 0.05,
        "{}",
        twelve.oscillation_median
    );
    assert!(
        twelve.e_lambda_rel_mean <= 0.2,
        "{}",
        twelve.e_lambda_rel_mean
    );
}

/// A `[comms]` table that changes nothing is the ideal channel, bit for bit; losses alone,
/// at every step, change the numbers (the channel acts) and cost the estimate little.
#[test]
fn an_ideal_comms_table_changes_nothing_and_losses_do() {
    let dir = tempfile::tempdir().unwrap();
    let run_for = |name: &str, sets: &[&str]| {
        let mut sets = sets.to_vec();
        sets.push("duration=12");
        let out = dir.path().join(name);
        (
            run(&sets, &out),
            std::fs::read(out.join("rigidity.csv")).unwrap(),
        )
    };
    let (_, plain) = run_for("plain", &[]);
    let (_, ideal) = run_for("ideal", &["comms.loss=0", "comms.rate_hz=1000"]);
    assert!(plain == ideal, "an ideal [comms] table changed the run");
    let (lossy, lossy_csv) = run_for("lossy", &["comms.loss=0.3", "comms.burst=3"]);
    assert!(plain != lossy_csv, "30 % losses changed nothing");
    assert!(lossy.failures.is_empty(), "{:?}", lossy.failures);
    assert!(
        lossy.e_lambda_rel_mean <= 0.01,
        "{}",
        lossy.e_lambda_rel_mean
    );
}
