//! The `dmoc` command line. Each subcommand lives in `src/cli/<name>.rs` as an `Args` struct
//! and a `run` function; this file only dispatches.

use clap::{Parser, Subcommand};

mod cli;

#[derive(Parser)]
#[command(
    name = "dmoc",
    version = concat!(env!("CARGO_PKG_VERSION"), " (Ipopt ", env!("DMOC_IPOPT_VERSION"), ")"),
    about = "Discrete mechanics and optimal control under uncertainty"
)]
struct Cli {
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
    /// Compute the Pareto front under uncertainty (reference-point method) and its figures.
    Pareto(cli::pareto::Args),
    /// Minimize the control effort subject to a (smoothed) probability of failure.
    Chance(cli::chance::Args),
    /// Accuracy and cost of the sample rules against the file's own (writes a Markdown table).
    Study(cli::study::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Hs(a) => cli::hs::run(a),
        Command::Check(a) => cli::check::run(a),
        Command::Ocp(a) => cli::ocp::run(a),
        Command::Pareto(a) => cli::pareto::run(a),
        Command::Chance(a) => cli::chance::run(a),
        Command::Study(a) => cli::study::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
