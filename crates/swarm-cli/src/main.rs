//! `swarm`: the user-facing command line of rigidswarm.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `println!` that hands the write error back (a closed pipe, a full disk) instead of
/// panicking.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err(crate::StdoutError)
    }};
}

/// Writing to stdout failed. A reader that closed the pipe (`swarm check … | head -1`)
/// ends the command quietly with status 0; any other failure (`> /dev/full`) is status 1.
#[derive(Debug)]
pub(crate) struct StdoutError(pub std::io::Error);

impl std::fmt::Display for StdoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("cannot write to stdout")
    }
}

impl std::error::Error for StdoutError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

mod batch_cmd;
mod generate_cmd;
mod launch_cmd;
mod rigidity_cmd;
mod sim_cmd;
mod suite;

/// Exit status for input the command refuses (bad file, bad JSON, invalid framework or
/// config); the same status clap uses for bad flags.
const EXIT_BAD_INPUT: u8 = 2;
/// Exit status for a run that started but failed (diverged, could not write its files).
const EXIT_RUN_FAILED: u8 = 1;

/// The one error → exit status mapping of `swarm`: a run that started and failed is 1;
/// everything else (flags, files, JSON, configs, run ids) is the user's input, 2.
fn exit_code(error: &anyhow::Error) -> u8 {
    let failed_run = error.chain().any(|cause| {
        cause
            .downcast_ref::<sim::SimError>()
            .is_some_and(|e| !matches!(e, sim::SimError::Config(_)))
            || cause
                .downcast_ref::<wire::WireError>()
                .is_some_and(|e| !e.is_bad_input())
    });
    let generator_bug = error
        .chain()
        .any(|cause| cause.downcast_ref::<generate_cmd::GeneratorBug>().is_some());
    let stdout_failed = error
        .chain()
        .any(|cause| cause.downcast_ref::<StdoutError>().is_some());
    if failed_run || stdout_failed || generator_bug {
        EXIT_RUN_FAILED
    } else {
        EXIT_BAD_INPUT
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
run started but failed (diverged, or its files could not be written), 5 when a run (or the \
run `swarm report` rebuilds) went to its end unsound: rigidity lost (true lambda7 <= \
lambda_min), a collision, or the estimate diverged; a line starting FAILED on stderr says \
which, and summary.json lists them under \"failures\". `swarm launch` exits with world-sim's \
status (see `swarm launch --help`)."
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
    Batch(batch_cmd::BatchArgs),
    Generate(generate_cmd::GenerateArgs),
    Report(sim_cmd::ReportArgs),
    // Boxed: its flags make it several times the size of the other commands.
    Launch(Box<launch_cmd::LaunchArgs>),
    /// Join one host's share of a run to the other hosts' over Zenoh: runs `swarm-bridge`
    /// (built apart: `cargo build --release -p bridge`) with these arguments; `swarm bridge
    /// --help` prints its flags.
    #[command(disable_help_flag = true)]
    Bridge {
        #[arg(
            trailing_var_arg = true,
            allow_hyphen_values = true,
            value_name = "ARGS"
        )]
        args: Vec<std::ffi::OsString>,
    },
}

/// `swarm bridge`: replaces this process with `swarm-bridge` from this executable's
/// directory; returns only on failure.
fn bridge(args: &[std::ffi::OsString]) -> anyhow::Result<u8> {
    use anyhow::Context as _;
    use std::os::unix::process::CommandExt as _;
    let exe = std::env::current_exe().context("locate the swarm executable")?;
    let bridge = exe.with_file_name("swarm-bridge");
    if !bridge.is_file() {
        return Err(cli_args::BadInput(format!(
            "{} not found: the bridge is a package of its own (`cargo build --release -p bridge`)",
            bridge.display()
        ))
        .into());
    }
    let error = std::process::Command::new(&bridge).args(args).exec();
    Err(anyhow::anyhow!("start {}: {error}", bridge.display()))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Rigidity(args) => rigidity_cmd::run(&args).map(|()| 0),
        Command::Check(args) => sim_cmd::check(&args).map(|()| 0),
        Command::Sim(args) => sim_cmd::run(&args),
        Command::Batch(args) => batch_cmd::run(&args),
        Command::Generate(args) => generate_cmd::run(&args),
        Command::Report(args) => sim_cmd::report(&args),
        Command::Launch(args) => launch_cmd::run(&args),
        Command::Bridge { args } => bridge(&args),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(error)
            if error.chain().any(|cause| {
                cause
                    .downcast_ref::<StdoutError>()
                    .is_some_and(|e| e.0.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        Err(error) => {
            // One line: the chain of causes joined, so scripts can grep it.
            eprintln!("swarm: error: {error:#}");
            ExitCode::from(exit_code(&error))
        }
    }
}
