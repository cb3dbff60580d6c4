//! `[agents] layout`: a team described instead of listed.

use scenario::Scenario;

fn open_field_with(agents: &str, sets: &[&str]) -> Result<Scenario, scenario::ConfigError> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/open-field.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let start = text.find("positions = [").unwrap();
    let end = start + text[start..].find("\n]\n").unwrap() + 2;
    // Derived gains: the open field's hand-tuned ones are for six robots.
    let text: String = format!("{}{agents}{}", &text[..start], &text[end..])
        .lines()
        .filter(|l| {
            !["gamma =", "k_p =", "k_i =", "projected ="]
                .iter()
                .any(|k| l.starts_with(k))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml_str(&text, "layout-test", &sets)
}

#[test]
fn a_lattice_layout_gives_its_grid_and_the_resolved_config_lists_the_positions() {
    let layout =
        r#"layout = { kind = "lattice", n = 12, spacing = 3.2, center = [1.0, 2.0, 4.0] }"#;
    let s = open_field_with(layout, &["operators=[]"]).unwrap();
    assert_eq!(s.n(), 12);
    // 3 × 2 × 2, centred: x in {-2.2, 1, 4.2}, y in {0.4, 3.6}, z in {2.4, 5.6}.
    let p = &s.agents.positions;
    assert_eq!(p[0], [1.0 - 3.2, 2.0 - 1.6, 4.0 - 1.6]);
    assert_eq!(p[11], [1.0 + 3.2, 2.0 + 1.6, 4.0 + 1.6]);
    let resolved = s.to_toml();
    assert!(!resolved.contains("layout"), "{resolved}");
    let again = Scenario::from_toml_str(&resolved, "resolved", &[]).unwrap();
    assert_eq!(again.agents.positions, s.agents.positions);
    assert_eq!(again.config_hash(), s.config_hash());
}

#[test]
fn jitter_follows_the_layout_seed() {
    let with_seed = |seed: u64| {
        open_field_with(
            &format!(
                r#"layout = {{ kind = "octahedron", n = 6, spacing = 4.0, jitter = 0.2, seed = {seed} }}"#
            ),
            &[],
        )
        .unwrap()
        .agents
        .positions
    };
    assert_eq!(with_seed(3), with_seed(3));
    assert_ne!(with_seed(3), with_seed(4));
}

#[test]
fn bad_layouts_are_refused_naming_the_key() {
    let cases = [
        (
            r#"positions = [[0.0, 0.0, 3.0]]
layout = { kind = "lattice", n = 12, spacing = 3.2 }"#,
            "agents.layout",
            "not both",
        ),
        (
            r#"layout = { kind = "lattice", n = 2, spacing = 3.2 }"#,
            "agents.layout.n = 2",
            "3..=64",
        ),
        (
            r#"layout = { kind = "lattice", n = 65, spacing = 3.2 }"#,
            "agents.layout.n = 65",
            "3..=64",
        ),
        (
            r#"layout = { kind = "octahedron", n = 8, spacing = 3.2 }"#,
            "agents.layout.n = 8",
            "6 robots",
        ),
        (
            r#"layout = { kind = "lattice", n = 12, spacing = 0.0 }"#,
            "agents.layout.spacing = 0",
            "> 0",
        ),
        (
            r#"layout = { kind = "lattice", n = 12, spacing = 3.2, jitter = 1.0 }"#,
            "agents.layout.jitter = 1",
            "spacing/4",
        ),
        (
            r#"layout = { kind = "sphere", n = 12, spacing = 3.2 }"#,
            "agents.layout.kind",
            "unknown variant",
        ),
        (
            r#"layout = { kind = "lattice", n = 12, spacing = 3.2, pitch = 1.0 }"#,
            "agents.layout",
            "unknown field",
        ),
    ];
    for (agents, key, reason) in cases {
        let err = open_field_with(agents, &["operators=[]"])
            .unwrap_err()
            .to_string();
        assert!(err.contains(key) && err.contains(reason), "{agents}: {err}");
    }
}

/// A team beyond six whose special agent an operator steers gets a warning naming the
/// key; the shipped lattices (an inner, unsteered special agent) and the six-robot
/// default (the paper's choice) get none.
#[test]
fn an_operated_special_agent_in_a_large_team_is_warned_about() {
    let layout = r#"layout = { kind = "lattice", n = 12, spacing = 3.2 }"#;
    let operated = open_field_with(layout, &["agents.special=0"]).unwrap();
    let warnings = operated.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].starts_with("agents.special = 0"),
        "{}",
        warnings[0]
    );
    let inner = open_field_with(layout, &["agents.special=7"]).unwrap();
    assert!(inner.warnings().is_empty(), "{:?}", inner.warnings());
    let configs = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
    for name in [
        "paper-six-quadrotors.toml",
        "lattice-12.toml",
        "lattice-24.toml",
        "lattice-48.toml",
    ] {
        let s = Scenario::load(&configs.join(name), &[]).unwrap();
        assert!(s.warnings().is_empty(), "{name}: {:?}", s.warnings());
    }
}
