use scenario::apply_override;

fn tree() -> toml::Table {
    r#"
seed = 1
[agents]
positions = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]
[[operators]]
agent = 0
max_speed = 0.4
"#
    .parse()
    .unwrap()
}

#[test]
fn overrides_set_nested_keys_array_items_and_strings() {
    let mut t = tree();
    apply_override(&mut t, "seed=7").unwrap();
    apply_override(&mut t, "estimator.mode=paper").unwrap();
    apply_override(&mut t, "agents.positions.1=[2.0, 3.0, 4.0]").unwrap();
    apply_override(&mut t, "operators.0.max_speed=0.25").unwrap();
    apply_override(
        &mut t,
        "estimator.projected = { k1 = 1.0, k2 = 2.0, k3 = 3.0 }",
    )
    .unwrap();
    assert_eq!(t["seed"].as_integer(), Some(7));
    assert_eq!(t["estimator"]["mode"].as_str(), Some("paper"));
    assert_eq!(t["agents"]["positions"][1][2].as_float(), Some(4.0));
    assert_eq!(t["operators"][0]["max_speed"].as_float(), Some(0.25));
    assert_eq!(t["estimator"]["projected"]["k3"].as_float(), Some(3.0));
}

#[test]
fn malformed_overrides_are_refused_with_the_assignment() {
    let mut t = tree();
    for (bad, needle) in [
        ("seed", "expected KEY=VALUE"),
        ("=3", "empty key segment"),
        ("agents.positions.9=[0,0,0]", "index 9 out of range"),
        ("agents.positions.x=1", "numeric index"),
        ("seed.deeper=1", "not a table or array"),
    ] {
        let error = apply_override(&mut t, bad).unwrap_err().to_string();
        assert!(
            error.contains(bad) && error.contains(needle),
            "{bad}: {error}"
        );
    }
}
