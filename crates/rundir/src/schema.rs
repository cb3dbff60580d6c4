//! The files of a run directory and their columns: written by the recorder, checked and
//! read back by `swarm report`, from these lists only.

/// The CSV time series, in the order the recorder opens them.
pub const RIGIDITY_CSV: &str = "rigidity.csv";
pub const TRUTH_CSV: &str = "truth.csv";
pub const AGENTS_CSV: &str = "agents.csv";
pub const WEIGHTS_CSV: &str = "weights.csv";
pub const EVENTS_CSV: &str = "events.csv";
pub const CONFIG_TOML: &str = "config.toml";
pub const META_JSON: &str = "meta.json";
pub const SUMMARY_JSON: &str = "summary.json";

/// The fixed columns of `rigidity.csv`; `lambda7_hat_<i>` per agent follow, then
/// `lambda8_hat_<i>`, then `lambda7_bound_<i>` (the certificate, empty where an agent has
/// none).
pub const RIGIDITY_COLUMNS: [&str; 7] = [
    "t_s",
    "lambda7",
    "lambda8",
    "lambda_gap",
    "edges",
    "e_lambda",
    "e_lambda_rel",
];

/// Per-robot columns of `truth.csv`, as `robot<i>_<quantity>`.
pub const TRUTH_QUANTITIES: [&str; 9] = [
    "ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps",
];

/// Per-agent columns of `agents.csv`, as `agent<i>_<quantity>`.
pub const AGENT_QUANTITIES: [&str; 10] = [
    "px_hat_m",
    "py_hat_m",
    "pz_hat_m",
    "vx_hat",
    "vy_hat",
    "vz_hat",
    "lambda7_hat",
    "cmd_x_mps",
    "cmd_y_mps",
    "cmd_z_mps",
];

/// The columns of `weights.csv`, in long form: one row per logged instant and sensed pair
/// `u < v` (within sensing range; an occluded pair has a row with `gamma_los` and `w` 0),
/// so that the file grows with the links, not with n².
pub const WEIGHT_COLUMNS: [&str; 8] = [
    "t_s",
    "u",
    "v",
    "w",
    "alpha",
    "beta",
    "gamma_range",
    "gamma_los",
];

/// The columns of `events.csv`.
pub const EVENT_COLUMNS: [&str; 4] = ["t_s", "event", "subject", "detail"];

fn per<'a>(prefix: &'a str, n: usize, quantities: &'a [&str]) -> impl Iterator<Item = String> + 'a {
    (0..n).flat_map(move |i| quantities.iter().map(move |q| format!("{prefix}{i}_{q}")))
}

/// `rigidity.csv`'s header for `n` agents.
pub fn rigidity_header(n: usize) -> Vec<String> {
    RIGIDITY_COLUMNS
        .iter()
        .map(|s| s.to_string())
        .chain((0..n).map(|i| format!("lambda7_hat_{i}")))
        .chain((0..n).map(|i| format!("lambda8_hat_{i}")))
        .chain((0..n).map(|i| format!("lambda7_bound_{i}")))
        .collect()
}

/// `truth.csv`'s header.
pub fn truth_header(n: usize) -> Vec<String> {
    std::iter::once("t_s".to_owned())
        .chain(per("robot", n, &TRUTH_QUANTITIES))
        .collect()
}

/// `agents.csv`'s header.
pub fn agents_header(n: usize) -> Vec<String> {
    std::iter::once("t_s".to_owned())
        .chain(per("agent", n, &AGENT_QUANTITIES))
        .collect()
}
