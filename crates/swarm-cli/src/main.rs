//! `swarm`: the user-facing command line of rigidswarm.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod rigidity_cmd;
mod sim_cmd;

/// Exit status for input the command refuses (bad file, bad JSON, invalid framework or
/// config); the same status clap uses for bad flags.
const EXIT_BAD_INPUT: u8 = 2;
/// Exit status for a run that started but failed (diverged, could not write its files).
const EXIT_RUN_FAILED: u8 = 1;

fn exit_code(error: &anyhow::Error) -> u8 {
    match error.downcast_ref::<sim::SimError>() {
        Some(sim::SimError::Config(_)) | None => EXIT_BAD_INPUT,
        Some(_) => EXIT_RUN_FAILED,
    }
}

#[derive(Parser)]
#[command(
    name = "swarm",
    version,
    about = "rigidswarm: decentralized rigidity maintenance for robot teams with range-only sensing",
    long_about = "rigidswarm: decentralized rigidity maintenance for robot teams with range-only \
sensing (Zelazo, Franchi, Bülthoff, Robuffo Giordano). `swarm` is the user-facing command; \
run `swarm <COMMAND> --help` for each command's input and output formats.\n\n\
Exit status: 0 on success, 2 on bad input (the reason is one line on stderr), 1 when a \
run started but failed (diverged, or its files could not be written)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Rigidity(rigidity_cmd::RigidityArgs),
    Check(sim_cmd::CheckArgs),
    Sim(sim_cmd::SimArgs),
    Report(sim_cmd::ReportArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Rigidity(args) => rigidity_cmd::run(&args),
        Command::Check(args) => sim_cmd::check(&args),
        Command::Sim(args) => sim_cmd::run(&args),
        Command::Report(args) => sim_cmd::report(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: the chain of causes joined, so scripts can grep it.
            eprintln!("swarm: error: {error:#}");
            ExitCode::from(exit_code(&error))
        }
    }
}
