//! The run directory read back: CSV headers (Python's csv module), summary recomputed from
//! the CSVs against the live one, `run.mcap` through an MCAP reader, and `report` on a
//! good, a truncated and an empty directory.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde_json::Value;

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper-six-quadrotors.toml"
);

/// A 20 s run of the default scenario with range noise.
fn run(dir: &Path) -> rundir::Summary {
    // The paper's gradient law: it loses and regains links within 20 s, which exercises
    // the edge events (the smoother barrier law loses its first at 21 s).
    let overrides = [
        "duration=20".to_owned(),
        "sensing.range_noise=0.02".to_owned(),
        "controller.law=gradient".to_owned(),
    ];
    let (scenario, _) = sim::load_checked(Path::new(CONFIG), &overrides).unwrap();
    let stop = AtomicBool::new(false);
    sim::run(&scenario, &sim::RunOptions::quiet(dir, &stop)).unwrap()
}

#[test]
fn csvs_load_with_pythons_csv_module_with_the_documented_headers() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    check_with_python(dir.path(), 6);
}

/// `tests/check_run_dir.py` on a run directory of `n` robots passes.
fn check_with_python(dir: &Path, n: usize) {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/check_run_dir.py");
    let out = std::process::Command::new("python3")
        .arg(script)
        .arg(dir)
        .arg(n.to_string())
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn summary_recomputed_from_the_csvs_agrees_with_the_live_one() {
    let dir = tempfile::tempdir().unwrap();
    let live = run(dir.path());
    let again = report::report(dir.path()).unwrap();
    // Figures taken at the logged instants: identical.
    let exact = |name: &str, a: f64, b: f64| {
        assert!(
            a == b || (a.is_nan() && b.is_nan()),
            "{name}: live {a} vs recomputed {b}"
        )
    };
    exact("lambda7_min", live.lambda7_min, again.lambda7_min);
    exact(
        "lambda7_below_min_fraction",
        live.lambda7_below_min_fraction,
        again.lambda7_below_min_fraction,
    );
    exact("lambda_gap_min", live.lambda_gap_min, again.lambda_gap_min);
    exact(
        "lambda_gap_small_fraction",
        live.lambda_gap_small_fraction,
        again.lambda_gap_small_fraction,
    );
    exact(
        "oscillation_median",
        live.oscillation_median,
        again.oscillation_median,
    );
    exact(
        "oscillation_max",
        live.oscillation_max,
        again.oscillation_max,
    );
    exact(
        "centroid_displacement",
        live.centroid_displacement,
        again.centroid_displacement,
    );
    exact("e_lambda_mean", live.e_lambda_mean, again.e_lambda_mean);
    exact("e_lambda_p95", live.e_lambda_p95, again.e_lambda_p95);
    exact(
        "e_lambda_rel_mean",
        live.e_lambda_rel_mean,
        again.e_lambda_rel_mean,
    );
    exact(
        "e_lambda_rel_p95",
        live.e_lambda_rel_p95,
        again.e_lambda_rel_p95,
    );
    exact(
        "e_lambda_converged_s",
        live.e_lambda_converged_s,
        again.e_lambda_converged_s,
    );
    exact(
        "e_lambda8_rel_mean",
        live.e_lambda8_rel_mean,
        again.e_lambda8_rel_mean,
    );
    assert!(
        live.e_lambda8_rel_mean.is_finite(),
        "lambda8 estimates recorded"
    );
    exact(
        "position_error_mean",
        live.position_error_mean,
        again.position_error_mean,
    );
    exact(
        "position_error_max",
        live.position_error_max,
        again.position_error_max,
    );
    exact(
        "tracking_error_mean",
        live.tracking_error_mean,
        again.tracking_error_mean,
    );
    exact(
        "tracking_error_max",
        live.tracking_error_max,
        again.tracking_error_max,
    );
    assert_eq!(
        (live.collisions, live.edge_losses, live.edge_gains),
        (again.collisions, again.edge_losses, again.edge_gains)
    );
    assert!(live.edge_losses > 0, "the run exercises the edge events");
    // Figures the live run takes every tick, recomputed at the log rate: bounded by them.
    assert!(again.min_pair_distance >= live.min_pair_distance);
    assert!(again.edges_min >= live.edges_min && again.edges_max <= live.edges_max);
    assert_eq!(again.duration_s, live.duration_s);
}

#[test]
fn mcap_reads_back_with_the_expected_channels_schemas_and_counts() {
    let dir = tempfile::tempdir().unwrap();
    let live = run(dir.path());
    let bytes = std::fs::read(dir.path().join("run.mcap")).unwrap();
    let rows = std::fs::read_to_string(dir.path().join("rigidity.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let events = std::fs::read_to_string(dir.path().join("events.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut last_time = std::collections::BTreeMap::<String, u64>::new();
    let mut scenes = 0;
    let mut steered = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let channel = &message.channel;
        let schema = channel.schema.as_ref().expect("every channel has a schema");
        let expected = rundir::MCAP_CHANNELS
            .iter()
            .find(|(t, _)| *t == channel.topic)
            .expect("known topic");
        assert_eq!(schema.name, expected.1);
        if channel.topic == "/scene" {
            // Foxglove's own schema, from the foxglove crate: a protobuf file descriptor set.
            assert_eq!(channel.message_encoding, "protobuf");
            assert_eq!(schema.encoding, "protobuf");
            let own = <foxglove::messages::SceneUpdate as foxglove::Encode>::get_schema().unwrap();
            assert!(
                schema.data[..] == own.data[..],
                "the foxglove crate's schema"
            );
        } else {
            assert_eq!(channel.message_encoding, "json");
            assert_eq!(schema.encoding, "jsonschema");
            serde_json::from_slice::<Value>(&schema.data).expect("schema is JSON");
            serde_json::from_slice::<Value>(&message.data).expect("message is JSON");
        }
        // Timestamps are simulated time, non-decreasing per channel.
        let previous = last_time
            .insert(channel.topic.clone(), message.log_time)
            .unwrap_or(0);
        assert!(message.log_time >= previous || channel.topic == "/events");
        assert!(message.log_time as f64 <= live.duration_s * 1e9 + 1.0);
        if channel.topic == "/scene" {
            scenes += 1;
            let update: foxglove::messages::SceneUpdate =
                prost::Message::decode(&message.data[..]).unwrap();
            check_scene_update(&update, 6);
            // Both operators steer from the start: an arrow each, along their input.
            steered += usize::from(update.entities[3].arrows.len() == 2);
        }
        *counts.entry(channel.topic.clone()).or_default() += 1;
    }
    for topic in ["/rigidity", "/truth", "/agents", "/weights"] {
        assert_eq!(counts[topic], rows, "{topic}");
    }
    assert_eq!(counts.get("/events").copied().unwrap_or(0), events);
    // The scene at 10 Hz of the 50 Hz log.
    assert_eq!(scenes, rows.div_ceil(5));
    assert!(
        steered > scenes / 2,
        "{steered} of {scenes} scenes show both operators' inputs"
    );
}

/// What Foxglove's 3D panel draws of a `foxglove.SceneUpdate`: robots, obstacles and
/// links coloured by weight.
fn check_scene_update(update: &foxglove::messages::SceneUpdate, n: usize) {
    let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["robots", "obstacles", "links", "operators"]);
    for e in &update.entities {
        assert_eq!(e.frame_id, "world");
        assert!(e.timestamp.is_some() && e.lifetime.is_some());
    }
    let robots = &update.entities[0].spheres;
    assert_eq!(robots.len(), n);
    for s in robots {
        let p = s.pose.unwrap().position.unwrap();
        assert!(p.x.is_finite() && p.y.is_finite() && p.z > 0.0, "{p:?}");
        assert!(s.size.unwrap().x > 0.0 && s.color.unwrap().a == 1.0);
    }
    assert!(!update.entities[1].cylinders.is_empty(), "pillars drawn");
    let line = &update.entities[2].lines[0];
    assert_eq!(line.r#type, 2, "LINE_LIST");
    assert!(!line.points.is_empty() && line.points.len().is_multiple_of(2));
    assert_eq!(line.points.len(), line.colors.len());
    for c in &line.colors {
        assert!((c.r + c.g - 1.0).abs() < 1e-9, "red → green by weight");
    }
}

#[test]
fn report_redraws_every_figure_from_a_good_directory() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    report::report(dir.path()).unwrap();
    for name in report::FIGURES {
        let png = std::fs::read(dir.path().join(format!("{name}.png"))).unwrap();
        assert!(
            png.starts_with(b"\x89PNG") && png.len() > 10_000,
            "{name}.png"
        );
        let svg = std::fs::read_to_string(dir.path().join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("time [s]") || name == "trajectories_top",
            "{name}.svg"
        );
    }
}

/// `report.html`: every figure embedded byte for byte, nothing fetched from elsewhere, the
/// summary's verdict and figures, the events and the scenario on the page.
#[test]
fn report_html_is_one_self_contained_page_with_every_figure() {
    use base64::Engine as _;
    let dir = tempfile::tempdir().unwrap();
    let live = run(dir.path());
    report::report(dir.path()).unwrap();
    let page = std::fs::read_to_string(dir.path().join(report::REPORT_HTML)).unwrap();
    for name in report::FIGURES {
        let png = std::fs::read(dir.path().join(format!("{name}.png"))).unwrap();
        let marker =
            format!("<figure id=\"{name}\"><img alt=\"{name}\" src=\"data:image/png;base64,");
        let start = page
            .find(&marker)
            .unwrap_or_else(|| panic!("{name} not on the page"))
            + marker.len();
        let encoded = &page[start..start + page[start..].find('"').unwrap()];
        let embedded = base64::engine::general_purpose::STANDARD
            .decode(encoded)
            .unwrap();
        assert!(
            embedded == png,
            "{name}: the page's picture is not {name}.png"
        );
    }
    assert_eq!(page.matches("<figure ").count(), report::FIGURES.len());
    // Self-contained: no stylesheet, script or picture from anywhere else.
    for outside in ["src=\"http", "href=\"http", "<link", "src=\"//", "@import"] {
        assert!(!page.contains(outside), "the page loads {outside}…");
    }
    // The page says the run's verdict, whichever it is: the paper's gradient law with range
    // noise runs close to its barrier, and its soundness is not what this test is about.
    let verdict = if live.failures.is_empty() {
        "class=\"verdict sound\""
    } else {
        "class=\"verdict unsound\""
    };
    assert!(page.contains(verdict), "{verdict}");
    // The summary's figures at four significant figures: within half a unit of the fourth.
    let cell = "<tr><th>lambda7_min</th><td>";
    let start = page.find(cell).expect("lambda7_min on the page") + cell.len();
    let shown: f64 = page[start..start + page[start..].find('<').unwrap()]
        .parse()
        .unwrap();
    let unit = 10f64.powf(live.lambda7_min.abs().log10().floor() - 3.0);
    assert!(
        (shown - live.lambda7_min).abs() <= 0.5 * unit + 1e-12,
        "lambda7_min {shown} on the page, {} in the run",
        live.lambda7_min
    );
    assert!(page.contains("<tr><th>scenario</th><td>paper-six-quadrotors</td></tr>"));
    // The scenario as written, escaped where TOML has HTML's characters.
    let config = std::fs::read_to_string(dir.path().join("config.toml")).unwrap();
    assert!(
        page.contains(
            &config
                .replace('&', "&amp;")
                .replace('"', "&quot;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
                .replace('\'', "&#39;")
        )
    );
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    let rows = events.lines().count() - 1;
    assert!(
        rows > 0 && page.contains(&format!("<p>{rows} events")),
        "{rows} events"
    );
    assert!(
        page.contains("<tr><th>mode</th><td>in-process</td></tr>"),
        "meta.json's table"
    );

    // An unsound run says so first.
    let data = report::RunData::load(dir.path()).unwrap();
    let crashed = rundir::Summary {
        collisions: 2,
        failures: vec![rundir::Failure::Collision],
        ..live
    };
    report::write_html(dir.path(), &data, &crashed).unwrap();
    let page = std::fs::read_to_string(dir.path().join(report::REPORT_HTML)).unwrap();
    assert!(
        page.contains("<p class=\"verdict unsound\">FAILED: paper-six-quadrotors: COLLISION: 2"),
        "the verdict"
    );
}

#[test]
fn report_refuses_truncated_and_empty_directories_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    // Truncated: the last third of truth.csv gone, mid-line.
    let truth = dir.path().join("truth.csv");
    let text = std::fs::read_to_string(&truth).unwrap();
    std::fs::write(&truth, &text[..text.len() * 2 / 3]).unwrap();
    let error = report::report(dir.path()).unwrap_err().to_string();
    assert!(error.contains("truth.csv"), "{error}");
    // Truncated at a line end: fewer rows than rigidity.csv.
    let whole_lines = &text[..text[..text.len() / 2].rfind('\n').unwrap() + 1];
    std::fs::write(&truth, whole_lines).unwrap();
    let error = report::report(dir.path()).unwrap_err().to_string();
    assert!(
        error.contains("truth.csv") && error.contains("truncated"),
        "{error}"
    );
    // The same cut in a run that was killed (no summary.json): the cut line and the rows
    // the other files have beyond it are left out, and the rest is reported.
    let live = dir.path().join("summary.json");
    let kept = std::fs::read_to_string(&live).unwrap();
    std::fs::remove_file(&live).unwrap();
    std::fs::write(&truth, &text[..text.len() / 2]).unwrap();
    let summary = report::report(dir.path()).unwrap();
    assert!(!summary.completed && summary.exit_reason.contains("without a summary"));
    assert_eq!(summary.exit, rundir::RunEnd::Unknown);
    let whole_rows = text[..text.len() / 2].matches('\n').count() - 1;
    let expected = whole_rows as f64 / 50.0;
    assert!(
        (summary.duration_s - expected).abs() < 0.05,
        "{} s reported, {expected} s in whole rows",
        summary.duration_s
    );
    std::fs::write(&live, kept).unwrap();
    std::fs::write(&truth, &text).unwrap();
    // A file missing.
    std::fs::remove_file(dir.path().join("weights.csv")).unwrap();
    let error = report::report(dir.path()).unwrap_err().to_string();
    assert!(
        error.contains("weights.csv") && error.contains("missing"),
        "{error}"
    );
    // An empty directory.
    let empty = tempfile::tempdir().unwrap();
    let error = report::report(empty.path()).unwrap_err().to_string();
    assert!(
        error.contains("config.toml") && error.contains("missing"),
        "{error}"
    );
    // An empty CSV.
    let partial = tempfile::tempdir().unwrap();
    run(partial.path());
    std::fs::write(partial.path().join("rigidity.csv"), "").unwrap();
    let error = report::report(partial.path()).unwrap_err().to_string();
    assert!(
        error.contains("rigidity.csv") && error.contains("empty"),
        "{error}"
    );
}

/// A `summary.json` or `meta.json` that does not parse — cut short, empty, of the wrong
/// type, or missing its fields — is refused naming the file (status 2 in `swarm report`),
/// never taken for a killed run.
#[test]
fn report_refuses_a_malformed_summary_or_meta_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    for (name, bad) in [
        ("summary.json", "{"),
        ("summary.json", ""),
        ("summary.json", "null"),
        ("summary.json", "[]"),
        ("summary.json", "{\"completed\":true}"),
        ("meta.json", "{"),
        ("meta.json", ""),
        ("meta.json", "null"),
        ("meta.json", "[]"),
        ("meta.json", "{\"completed\":true}"),
    ] {
        let path = dir.path().join(name);
        let kept = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, bad).unwrap();
        let error = report::report(dir.path())
            .map(|s| format!("accepted: {}", s.exit_reason))
            .unwrap_or_else(|e| e.to_string());
        assert!(
            error.contains(name) && !error.starts_with("accepted"),
            "{name} = {bad:?}: {error}"
        );
        std::fs::write(&path, kept).unwrap();
    }
    report::report(dir.path()).expect("whole again");
}

/// An infinity anywhere (it would hang the plots' axis ranges at 100 % CPU), a time
/// that is NaN, negative or not increasing: refused, naming the file, the row and the
/// column.
#[test]
fn report_refuses_non_finite_values_and_bad_times() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    let rigidity = dir.path().join("rigidity.csv");
    let text = std::fs::read_to_string(&rigidity).unwrap();
    let lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let edit = |row: usize, column: usize, value: &str, lines: &[String]| -> String {
        let mut out = lines.to_vec();
        let mut fields: Vec<&str> = out[row].split(',').collect();
        fields[column] = value;
        out[row] = fields.join(",");
        out.join("\n") + "\n"
    };
    let cases = [
        (5, 1, "inf", "lambda7 = \"inf\" is not finite"),
        (7, 3, "-inf", "lambda_gap = \"-inf\" is not finite"),
        (4, 0, "NaN", "t_s = NaN must be a time"),
        (1, 0, "-0.5", "t_s = -0.5 must be a time"),
        (9, 0, "0.04", "must be a time >= 0 after the previous row's"),
    ];
    for (row, column, value, expected) in cases {
        std::fs::write(&rigidity, edit(row, column, value, &lines)).unwrap();
        let error = report::report(dir.path()).unwrap_err().to_string();
        assert!(
            error.contains("rigidity.csv") && error.contains(expected),
            "{value}: {error}"
        );
    }
}

/// `weights.csv` in long form: at every logged instant one row per pair within sensing
/// range of the true positions (truth.csv), so the file grows with the links, not n²;
/// fig. 9 of a 12-robot team (66 pairs) is one heat map; a bad pair or an instant that
/// rigidity.csv lacks is refused.
#[test]
fn weights_csv_lists_the_sensed_pairs_and_fig9_of_twelve_robots_is_a_heat_map() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/lattice-12.toml");
    let dir = tempfile::tempdir().unwrap();
    let overrides = ["duration=4".to_owned()];
    let (scenario, _) = sim::load_checked(Path::new(config), &overrides).unwrap();
    let stop = AtomicBool::new(false);
    let options = sim::RunOptions::quiet(dir.path(), &stop);
    sim::run(&scenario, &options).unwrap();
    let n = scenario.n();
    let range = scenario.weights.sensing_range;

    let read = |name: &str| {
        let mut reader = csv::Reader::from_path(dir.path().join(name)).unwrap();
        let header: Vec<String> = reader
            .headers()
            .unwrap()
            .iter()
            .map(str::to_owned)
            .collect();
        let rows: Vec<Vec<String>> = reader
            .records()
            .map(|r| r.unwrap().iter().map(str::to_owned).collect())
            .collect();
        (header, rows)
    };
    let (truth_header, truth) = read("truth.csv");
    let (_, weights) = read("weights.csv");
    let column = |name: String| truth_header.iter().position(|h| *h == name).unwrap();
    let mut in_range_total = 0;
    for row in &truth {
        let p: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                ["x_m", "y_m", "z_m"].map(|q| row[column(format!("robot{i}_{q}"))].parse().unwrap())
            })
            .collect();
        let distance = |u: usize, v: usize| {
            (0..3)
                .map(|k| (p[u][k] - p[v][k]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let mut expected: Vec<(usize, usize)> = rigidity::complete_graph(n)
            .into_iter()
            .map(|[u, v]| (u, v))
            .filter(|&(u, v)| distance(u, v) < range)
            .collect();
        let mut listed: Vec<(usize, usize)> = weights
            .iter()
            .filter(|w| w[0] == row[0])
            .map(|w| (w[1].parse().unwrap(), w[2].parse().unwrap()))
            .collect();
        expected.sort_unstable();
        listed.sort_unstable();
        assert_eq!(listed, expected, "t = {}", row[0]);
        in_range_total += expected.len();
    }
    assert_eq!(weights.len(), in_range_total);
    assert!(
        weights.len() < truth.len() * n * (n - 1) / 2,
        "fewer rows than every pair at every instant"
    );

    check_with_python(dir.path(), n);

    report::report(dir.path()).unwrap();
    let svg = std::fs::read_to_string(dir.path().join("fig9_weights.svg")).unwrap();
    assert!(svg.contains("pair u-v") && svg.contains("pairs ever in sensing range"));

    let path = dir.path().join("weights.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let original = lines[3].clone();
    let fields: Vec<&str> = original.split(',').collect();
    let swapped = [fields[0], fields[2], fields[1]]
        .into_iter()
        .chain(fields[3..].iter().copied())
        .collect::<Vec<_>>()
        .join(",");
    lines[3] = swapped;
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let error = report::report(dir.path()).unwrap_err().to_string();
    assert!(
        error.contains("weights.csv") && error.contains("row 4") && error.contains("u < v"),
        "{error}"
    );
    lines[3] = std::iter::once("0.0005")
        .chain(fields[1..].iter().copied())
        .collect::<Vec<_>>()
        .join(",");
    lines.truncate(4);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let error = report::report(dir.path()).unwrap_err().to_string();
    assert!(
        error.contains("weights.csv") && error.contains("not an instant of rigidity.csv"),
        "{error}"
    );
}
