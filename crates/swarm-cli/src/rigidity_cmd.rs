//! `swarm rigidity`: λ7 and friends of a weighted framework given as JSON.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use rigidity::analysis::{FrameworkInput, FrameworkReport};

#[derive(Args)]
#[command(
    about = "Rigidity eigenvalue, rank and gradient of a weighted 3-D framework (JSON in, JSON out)",
    long_about = "Reads a weighted framework as JSON and prints its rigidity figures as JSON.\n\n\
INPUT (a file, or `-`/nothing for stdin):\n  \
{\"positions\": [[x,y,z], ...], \"edges\": [[i,j], ...], \"weights\": [w, ...], \"params\": {...}}\n  \
positions  n >= 3 finite points in metres (required)\n  \
edges      pairs of agent indices, 0-based, no self-loops or duplicates (default: complete graph)\n  \
weights    one finite weight >= 0 per edge (default: all 1, or those of params)\n  \
params     a scenario's [weights] table as JSON (keys sensing_range, formation_distance, ...; \
missing keys take their defaults): the weights of eq. 11 without obstacles, instead of weights\n\n\
OUTPUT (stdout):\n  \
{\"n\", \"lambda7\", \"lambda8\", \"rank\", \"infinitesimally_rigid\", \"eigenvalues\", \"eigenvector\", \"gradient\", \"edges\", \"weights\"}\n  \
lambda7/lambda8        7th/8th smallest eigenvalue of R(p)^T W R(p) (one weight per edge, not squared)\n  \
rank                   rank of the weighted rigidity matrix (relative tolerance 1e-8 * max(1, lambda_max))\n  \
infinitesimally_rigid  lambda7 > 0 under the same tolerance, i.e. rank = 3n - 6\n  \
eigenvalues            all 3n eigenvalues, ascending\n  \
eigenvector            the unit eigenvector of lambda7, n x 3 (its sign is arbitrary)\n  \
gradient               d(lambda7)/d(p_i), n x 3, weights held fixed; null when lambda7 is not simple\n  \
edges, weights         the edges analysed and their weights\n\n\
Bad input (n < 3, n > 400, a coordinate beyond ±1e6 m, NaN or infinity, index out of range, self-loop, duplicate edge, negative \
weight, wrong number of weights, malformed JSON, unknown keys) exits with status 2 and one \
line on stderr."
)]
pub struct RigidityArgs {
    /// JSON file with the framework; `-` or nothing reads stdin.
    #[arg(value_name = "FILE|-")]
    input: Option<PathBuf>,
}

pub fn run(args: &RigidityArgs) -> Result<()> {
    let (name, text) = read_input(args.input.as_ref())?;
    let parsed: FrameworkInput =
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

fn analyse(input: FrameworkInput) -> Result<FrameworkReport> {
    Ok(rigidity::analysis::analyse(&input)?)
}
