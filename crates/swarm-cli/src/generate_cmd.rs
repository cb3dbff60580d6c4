//! `swarm generate`: a directory of scenarios from the families of `scenario::generate`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use scenario::generate::{self, Family, Motion, Room, Spec};

#[derive(Args)]
#[command(
    about = "Write a suite of generated scenarios (team families x rooms x operator motions x sizes x seeds)",
    long_about = "Writes one scenario TOML per combination into --out, each accepted by `swarm check` \
(the generator loads what it writes and fails if the loader refuses it). Teams: lattice, blob (random), \
sphere, ring; rooms: none, pillar (on the path), forest, wall (with a gap), lamps (at mid-height); \
operator motions: east, swap, split, push_teammate, push_obstacle, reverse, orbit, dive. The two \
operators steer the two front robots at --speed for the whole run; potential.lambda_min is 0.4 of \
the start's lambda7; gains and barrier levels are derived. By default every size meets every motion, \
with the family and the room rotated so that each size meets every family and each motion every room \
(--variants rotations), over --seeds seeds each. Run the suite with `swarm batch DIR`.\n\n\
Exit status: 0 written, 2 bad flags, 1 a file could not be written or a scenario was refused (a bug)."
)]
pub struct GenerateArgs {
    /// Directory to write into (created; existing files of the same names are replaced).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Team sizes, comma-separated (3..=64).
    #[arg(long, default_value = "6,8,12,20,32,48", value_delimiter = ',')]
    sizes: Vec<usize>,
    /// Seeds per combination (1..=N).
    #[arg(long, default_value_t = 4)]
    seeds: u64,
    /// Family/room rotations per size and motion.
    #[arg(long, default_value_t = 1)]
    variants: usize,
    /// Simulated seconds per scenario.
    #[arg(long, default_value_t = 40.0)]
    duration: f64,
    /// The operators' speed (m/s), held for the whole run.
    #[arg(long, default_value_t = generate::OPERATOR_SPEED)]
    speed: f64,
    /// Only these families (comma-separated).
    #[arg(long, value_delimiter = ',')]
    families: Vec<Family>,
    /// Only these rooms (comma-separated).
    #[arg(long, value_delimiter = ',')]
    rooms: Vec<Room>,
    /// Only these motions (comma-separated).
    #[arg(long, value_delimiter = ',')]
    motions: Vec<Motion>,
    /// Every combination of the listed families, rooms and motions (and sizes, seeds)
    /// instead of the rotation.
    #[arg(long)]
    full: bool,
}

pub fn run(args: &GenerateArgs) -> Result<u8> {
    if args.seeds == 0 || args.variants == 0 {
        bail!(cli_args::BadInput(
            "--seeds and --variants: at least 1".to_owned()
        ));
    }
    if !(args.duration.is_finite() && args.duration > 0.0) {
        bail!(cli_args::BadInput(format!(
            "--duration {}: must be > 0 s",
            args.duration
        )));
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!(cli_args::BadInput(format!(
            "--speed {}: must be > 0 m/s",
            args.speed
        )));
    }
    let specs = select(args);
    if specs.is_empty() {
        bail!(cli_args::BadInput(
            "no scenario matches the filters".to_owned()
        ));
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| GeneratorBug(format!("create {}: {e}", args.out.display())))?;
    for spec in &specs {
        let g = generate::generate(spec)
            .with_context(|| {
                format!(
                    "the generator wrote a scenario the loader refuses ({})",
                    spec.name()
                )
            })
            .map_err(|e| anyhow::anyhow!(GeneratorBug(format!("{e:#}"))))?;
        let path = args.out.join(format!("{}.toml", g.name));
        std::fs::write(&path, &g.toml)
            .map_err(|e| GeneratorBug(format!("write {}: {e}", path.display())))?;
    }
    outln!(
        "swarm generate: {} scenarios in {}",
        specs.len(),
        args.out.display()
    )?;
    Ok(0)
}

/// The generator refused its own output (a bug) or could not write it: not the user's
/// input (status 1).
#[derive(Debug)]
pub(crate) struct GeneratorBug(pub String);

impl std::fmt::Display for GeneratorBug {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for GeneratorBug {}

fn pick<T: Copy>(given: &[T], all: &[T]) -> Vec<T> {
    if given.is_empty() {
        all.to_vec()
    } else {
        given.to_vec()
    }
}

fn select(args: &GenerateArgs) -> Vec<Spec> {
    let keep = |s: &Spec| {
        (args.families.is_empty() || args.families.contains(&s.family))
            && (args.rooms.is_empty() || args.rooms.contains(&s.room))
            && (args.motions.is_empty() || args.motions.contains(&s.motion))
    };
    let mut specs = if args.full {
        let families: Vec<Family> = pick(&args.families, &Family::ALL);
        let rooms: Vec<Room> = pick(&args.rooms, &Room::ALL);
        let motions: Vec<Motion> = pick(&args.motions, &Motion::ALL);
        let mut out = Vec::new();
        for &n in &args.sizes {
            for &family in &families {
                for &room in &rooms {
                    for &motion in &motions {
                        for seed in 1..=args.seeds {
                            out.push(Spec {
                                family,
                                room,
                                motion,
                                n,
                                seed,
                                duration: args.duration,
                                operator_speed: args.speed,
                            });
                        }
                    }
                }
            }
        }
        out
    } else {
        generate::suite(&args.sizes, args.seeds, args.variants, args.duration)
    };
    specs.retain(keep);
    for s in &mut specs {
        s.operator_speed = args.speed;
    }
    specs
}
