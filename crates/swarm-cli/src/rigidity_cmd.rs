//! `swarm rigidity`: λ7 and friends of a weighted framework given as JSON.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use rigidity::{Framework, Vec3, complete_graph, lambda7_gradient_fixed};
use serde::{Deserialize, Serialize};

#[derive(Args)]
#[command(
    about = "Rigidity eigenvalue, rank and gradient of a weighted 3-D framework (JSON in, JSON out)",
    long_about = "Reads a weighted framework as JSON and prints its rigidity figures as JSON.\n\n\
INPUT (a file, or `-`/nothing for stdin):\n  \
{\"positions\": [[x,y,z], ...], \"edges\": [[i,j], ...], \"weights\": [w, ...]}\n  \
positions  n >= 3 finite points in metres (required)\n  \
edges      pairs of agent indices, 0-based, no self-loops or duplicates (default: complete graph)\n  \
weights    one finite weight >= 0 per edge (default: all 1)\n\n\
OUTPUT (stdout):\n  \
{\"n\", \"lambda7\", \"lambda8\", \"rank\", \"infinitesimally_rigid\", \"eigenvalues\", \"gradient\"}\n  \
lambda7/lambda8        7th/8th smallest eigenvalue of R(p)^T W R(p) (one weight per edge, not squared)\n  \
rank                   rank of the weighted rigidity matrix (relative tolerance 1e-8 * max(1, lambda_max))\n  \
infinitesimally_rigid  lambda7 > 0 under the same tolerance, i.e. rank = 3n - 6\n  \
eigenvalues            all 3n eigenvalues, ascending\n  \
gradient               d(lambda7)/d(p_i), n x 3, weights held fixed; null when lambda7 is not simple\n\n\
Bad input (n < 3, n > 400, a coordinate beyond ±1e6 m, NaN or infinity, index out of range, self-loop, duplicate edge, negative \
weight, wrong number of weights, malformed JSON, unknown keys) exits with status 2 and one \
line on stderr."
)]
pub struct RigidityArgs {
    /// JSON file with the framework; `-` or nothing reads stdin.
    #[arg(value_name = "FILE|-")]
    input: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameworkJson {
    positions: Vec<[f64; 3]>,
    edges: Option<Vec<[usize; 2]>>,
    weights: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct RigidityReport {
    n: usize,
    lambda7: f64,
    lambda8: Option<f64>,
    rank: usize,
    infinitesimally_rigid: bool,
    eigenvalues: Vec<f64>,
    gradient: Option<Vec<[f64; 3]>>,
}

pub fn run(args: &RigidityArgs) -> Result<()> {
    let (name, text) = read_input(args.input.as_ref())?;
    let parsed: FrameworkJson =
        serde_json::from_str(&text).with_context(|| format!("{name}: invalid framework JSON"))?;
    let report = analyse(parsed).with_context(|| format!("{name}: invalid framework"))?;
    let mut stdout = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut stdout, &report).map_err(|e| crate::StdoutError(e.into()))?;
    writeln!(stdout).map_err(crate::StdoutError)?;
    Ok(())
}

fn read_input(path: Option<&PathBuf>) -> Result<(String, String)> {
    let mut text = String::new();
    match path {
        Some(p) if p.as_os_str() != "-" => {
            let name = p.display().to_string();
            text = std::fs::read_to_string(p).with_context(|| format!("cannot read {name}"))?;
            Ok((name, text))
        }
        _ => {
            std::io::stdin()
                .read_to_string(&mut text)
                .context("cannot read stdin")?;
            Ok(("<stdin>".to_owned(), text))
        }
    }
}

/// Largest team `swarm rigidity` decomposes: the dense 3n × 3n eigen-decomposition takes
/// about a second here and grows as n³ (n = 2000: minutes).
const MAX_AGENTS: usize = 400;
/// Largest coordinate magnitude, metres: far beyond any team, and far from the squares
/// of the rigidity matrix overflowing.
const MAX_COORDINATE: f64 = 1e6;

fn analyse(input: FrameworkJson) -> Result<RigidityReport> {
    let n = input.positions.len();
    if n > MAX_AGENTS {
        anyhow::bail!(
            "{n} positions: at most {MAX_AGENTS} agents (the decomposition grows as n^3)"
        );
    }
    if let Some((i, p)) = input
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| p.iter().any(|x| x.abs() > MAX_COORDINATE))
    {
        anyhow::bail!("positions[{i}] = {p:?}: coordinates must be within ±{MAX_COORDINATE} m");
    }
    let positions: Vec<Vec3> = input.positions.iter().map(|&p| Vec3::from(p)).collect();
    let pairs = input
        .edges
        .unwrap_or_else(|| complete_graph(positions.len()));
    let framework = Framework::from_parts(positions, &pairs, input.weights.as_deref())?;
    let spectrum = framework.spectrum();
    if spectrum.eigenvalues().iter().any(|x| !x.is_finite()) {
        anyhow::bail!("the weighted rigidity matrix overflows (weights too large)");
    }
    let gradient = spectrum.lambda7_is_simple().then(|| {
        lambda7_gradient_fixed(&framework, &spectrum.rigidity_eigenvector_blocks())
            .iter()
            .map(|g| [g.x, g.y, g.z])
            .collect()
    });
    Ok(RigidityReport {
        n: framework.n(),
        lambda7: spectrum.lambda7(),
        lambda8: spectrum.lambda8(),
        rank: spectrum.rank(),
        infinitesimally_rigid: spectrum.is_infinitesimally_rigid(),
        eigenvalues: spectrum.eigenvalues().to_vec(),
        gradient,
    })
}
