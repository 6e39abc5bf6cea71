//! The `dmoc` command line. Each subcommand lives in `src/cli/<name>.rs` as an `Args` struct
//! and a `run` function; this file only dispatches.

#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

mod cli;

#[derive(Parser)]
#[command(
    name = "dmoc",
    version = concat!(env!("CARGO_PKG_VERSION"), " (Ipopt ", env!("DMOC_IPOPT_VERSION"), ")"),
    about = "Discrete mechanics and optimal control under uncertainty"
)]
struct Cli {
    /// Run distributed over MPI even without a launcher's environment (pareto, chance, ocp,
    /// study, check-samples; started by `mpirun`/`srun` they are distributed anyway).
    #[arg(long, global = true)]
    mpi: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve the built-in Hock-Schittkowski problems (or one of them) and print a table.
    Hs(cli::hs::Args),
    /// Check a problem's derivatives against central differences.
    Check(cli::check::Args),
    /// Solve the deterministic optimal control problem (DMOC) of a problem file.
    Ocp(cli::ocp::Args),
    /// The homotopy classes of the deterministic problem: DMOC solves from many initial
    /// guesses, grouped by their motions.
    Classes(cli::classes::Args),
    /// Print a URDF robot's model at one configuration: joints, mass matrix, gravity torque,
    /// frame position.
    Model(cli::model::Args),
    /// Compute the Pareto front under uncertainty (reference-point method) and its figures.
    Pareto(cli::pareto::Args),
    /// Solve problems with each solver (Ipopt, SQP) and print a comparison table.
    Compare(cli::compare::Args),
    /// Solve an AMPL .nl file.
    Solve(cli::solve::Args),
    /// Benchmarks and result tables (.nl tapes, solving a folder of .nl files).
    Bench(cli::bench::Args),
    /// Minimize the control effort subject to a (smoothed) probability of failure.
    Chance(cli::chance::Args),
    /// Accuracy and cost of the sample rules against the file's own (writes a Markdown table).
    Study(cli::study::Args),
    /// Simulate every sample under one control sequence and report each one.
    CheckSamples(cli::check_samples::Args),
}

/// `dmoc … | head` closes stdout early; `println!` then panics with a broken pipe. Exit
/// quietly with the shell's SIGPIPE status instead of printing a backtrace.
fn quiet_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// The error and its causes on one line, each cause once: a cause whose text the message
/// already contains (an `Io` error prints its OS error itself) is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if text.contains(&c) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&c);
    }
    text
}

fn main() -> std::process::ExitCode {
    quiet_broken_pipe();
    // SIGINT / SIGTERM: the long runs (pareto, chance, solve, the AMPL protocol) stop cleanly
    // on a flag; every other subcommand exits at once, all with status 128 + signal.
    let cooperative = |s: anyhow::Result<cli::signals::Signals>| {
        s.unwrap_or_else(|e| {
            eprintln!("error: cannot install the signal handlers: {e}");
            std::process::exit(2)
        })
    };
    // The AMPL solver protocol (`dmoc STUB -AMPL`) is not a clap subcommand.
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    // Under a launcher, a command that is not distributed (solve, the AMPL protocol, hs, …)
    // runs on rank 0 alone: the others exit at once, so it solves, prints and writes once.
    let off_rank = dmoc::sampling::launcher_rank().is_some_and(|r| r != 0);
    if off_rank && cli::ampl::wants_ampl(&args) {
        return std::process::ExitCode::SUCCESS;
    }
    if cli::ampl::wants_ampl(&args) {
        let signals = cooperative(cli::signals::Signals::cooperative());
        return cli::ampl::run(&args, &signals);
    }
    if cli::ampl::wants_version(&args) {
        return cli::ampl::print_version();
    }
    let cli = Cli::parse();
    // MPI: only for the commands that evaluate samples, only under a launcher or --mpi;
    // ranks 1 … R−1 serve rank 0's evaluations and print nothing
    let sweeps = matches!(
        cli.command,
        Command::Pareto(_)
            | Command::Chance(_)
            | Command::Ocp(_)
            | Command::Classes(_)
            | Command::Study(_)
            | Command::CheckSamples(_)
            | Command::Bench(_)
    );
    let distributed =
        sweeps && (cli.mpi || (dmoc::sampling::AVAILABLE && dmoc::sampling::launched()));
    if !distributed && off_rank {
        return std::process::ExitCode::SUCCESS;
    }
    if distributed {
        if let Err(e) = dmoc::sampling::init() {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
        if dmoc::sampling::rank() != 0 {
            return cli::worker::run();
        }
    }
    let long = matches!(
        cli.command,
        Command::Pareto(_) | Command::Chance(_) | Command::Solve(_)
    );
    let signals = if long {
        Some(cooperative(cli::signals::Signals::cooperative()))
    } else {
        if let Err(e) = cli::signals::Signals::immediate() {
            eprintln!("error: cannot install the signal handlers: {e}");
            return std::process::ExitCode::from(2);
        }
        None
    };
    let signals = signals.as_ref();
    let result = match cli.command {
        Command::Hs(a) => cli::hs::run(a),
        Command::Check(a) => cli::check::run(a),
        Command::Ocp(a) => cli::ocp::run(a),
        Command::Classes(a) => cli::classes::run(a),
        Command::Model(a) => cli::model::run(a),
        Command::Pareto(a) => cli::pareto::run(a, signals.expect("installed")),
        Command::Compare(a) => cli::compare::run(a),
        Command::Solve(a) => cli::solve::run(a, signals.expect("installed")),
        Command::Bench(a) => cli::bench::run(a),
        Command::Chance(a) => cli::chance::run(a, signals.expect("installed")),
        Command::Study(a) => cli::study::run(a),
        Command::CheckSamples(a) => cli::check_samples::run(a),
    };
    dmoc::sampling::finish();
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            // stopped by a signal before anything was saved: still the signal's status
            match signals.and_then(|s| s.exit_code()) {
                Some(c) => std::process::ExitCode::from(c),
                None => std::process::ExitCode::from(2),
            }
        }
    }
}
