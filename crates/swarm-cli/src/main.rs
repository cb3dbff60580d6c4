//! `swarm`: the user-facing command line of rigidswarm.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod rigidity_cmd;

/// Exit status for input the command refuses (bad file, bad JSON, invalid framework);
/// the same status clap uses for bad flags.
const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser)]
#[command(
    name = "swarm",
    version,
    about = "rigidswarm: decentralized rigidity maintenance for robot teams with range-only sensing",
    long_about = "rigidswarm: decentralized rigidity maintenance for robot teams with range-only \
sensing (Zelazo, Franchi, Bülthoff, Robuffo Giordano). `swarm` is the user-facing command; \
run `swarm <COMMAND> --help` for each command's input and output formats.\n\n\
Exit status: 0 on success, 2 on bad input (the reason is one line on stderr)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Rigidity(rigidity_cmd::RigidityArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Rigidity(args) => rigidity_cmd::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: the chain of causes joined, so scripts can grep it.
            eprintln!("swarm: error: {error:#}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}
