use crate::ConfigError;

/// Applies one `KEY=VALUE` override to a parsed TOML tree. `KEY` is a dotted path
/// (`estimator.mode`, `agents.positions.2`, `operators.0.max_speed`; numbers index
/// arrays). `VALUE` is read as a TOML value (`3.5`, `[1, 2, 3]`, `true`, `"text"`); a
/// bare word that is not valid TOML is taken as a string, so `estimator.mode=paper`
/// works. Unknown keys are inserted and then refused by the schema like the file's.
pub fn apply_override(tree: &mut toml::Table, assignment: &str) -> Result<(), ConfigError> {
    let fail = |message: String| ConfigError::Override {
        assignment: assignment.to_owned(),
        message,
    };
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| fail("expected KEY=VALUE".to_owned()))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(fail("empty key segment".to_owned()));
    }
    let value = parse_value(raw.trim());
    let segments: Vec<&str> = key.split('.').collect();

    let mut root = toml::Value::Table(std::mem::take(tree));
    let result = assign(&mut root, &segments, value, &fail);
    let toml::Value::Table(table) = root else {
        unreachable!("the root stays a table")
    };
    *tree = table;
    result
}

fn assign(
    root: &mut toml::Value,
    segments: &[&str],
    value: toml::Value,
    fail: &dyn Fn(String) -> ConfigError,
) -> Result<(), ConfigError> {
    let key = segments.join(".");
    let (last, parents) = segments.split_last().expect("non-empty");
    let mut node = root;
    for (depth, segment) in parents.iter().enumerate() {
        let here = segments[..=depth].join(".");
        node = match node {
            toml::Value::Table(table) => table
                .entry(segment.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            toml::Value::Array(items) => {
                let index: usize = segment
                    .parse()
                    .map_err(|_| fail(format!("{here}: an array needs a numeric index")))?;
                let len = items.len();
                items.get_mut(index).ok_or_else(|| {
                    fail(format!("{here}: index {index} out of range (length {len})"))
                })?
            }
            _ => {
                return Err(fail(format!(
                    "{}: not a table or array",
                    segments[..depth].join(".")
                )));
            }
        };
    }
    match node {
        toml::Value::Table(table) => {
            table.insert(last.to_string(), value);
        }
        toml::Value::Array(items) => {
            let index: usize = last
                .parse()
                .map_err(|_| fail(format!("{key}: an array needs a numeric index")))?;
            let len = items.len();
            *items.get_mut(index).ok_or_else(|| {
                fail(format!("{key}: index {index} out of range (length {len})"))
            })? = value;
        }
        _ => return Err(fail(format!("{}: not a table or array", parents.join(".")))),
    }
    Ok(())
}

fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("value = {raw}");
    match doc.parse::<toml::Table>() {
        Ok(mut table) => table.remove("value").expect("parsed"),
        Err(_) => toml::Value::String(raw.to_owned()),
    }
}

/// The `--set` list of a command line plus its `--duration` and `--seed` shorthands (which
/// win, being applied last).
pub fn with_run_flags(
    overrides: &[String],
    duration: Option<f64>,
    seed: Option<u64>,
) -> Vec<String> {
    let mut all = overrides.to_vec();
    // Debug keeps the exponent (1e19, not twenty digits the TOML parser reads as an
    // integer too large for i64), and a fraction point on whole numbers.
    all.extend(duration.map(|d| format!("duration={d:?}")));
    all.extend(seed.map(|s| format!("seed={s}")));
    all
}
