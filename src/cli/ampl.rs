//! `dmoc STUB -AMPL`: the AMPL solver protocol (see `dmoc::nl::ampl`). Reached from a hook in
//! `main.rs` before clap parses the command line.

use std::path::Path;
use std::process::ExitCode;

use dmoc::nl::ampl;

/// `true` when the command line is `dmoc STUB -AMPL [...]`.
pub fn wants_ampl(args: &[std::ffi::OsString]) -> bool {
    args.len() >= 3 && args[2] == "-AMPL"
}

/// `dmoc -v`: the version line AMPL-protocol callers (Pyomo's `available()`) ask for.
pub fn wants_version(args: &[std::ffi::OsString]) -> bool {
    args.len() == 2 && args[1] == "-v"
}

pub fn print_version() -> ExitCode {
    println!(
        "dmoc {} (Ipopt {}), AMPL solver protocol",
        env!("CARGO_PKG_VERSION"),
        dmoc::IPOPT_VERSION
    );
    ExitCode::SUCCESS
}

pub fn run(args: &[std::ffi::OsString], signals: &super::signals::Signals) -> ExitCode {
    let stub = Path::new(&args[1]);
    // Options: the environment variable, then `key=value` words after `-AMPL` (Pyomo passes
    // both; repeated words are kept once). `subsolver=` is Pyomo's spelling of `solver=`.
    let mut words: Vec<String> = std::env::var(ampl::OPTIONS_ENV)
        .unwrap_or_default()
        .split_whitespace()
        .map(str::to_string)
        .collect();
    for a in &args[3..] {
        let w = a.to_string_lossy().replace("subsolver=", "solver=");
        if !words.contains(&w) {
            words.push(w);
        }
    }
    let options = words.join(" ");
    match ampl::run_with(stub, &options, Some(&signals.flag)) {
        Ok(o) => {
            println!("{}", o.message);
            match signals.exit_code() {
                Some(c) => ExitCode::from(c),
                None => ExitCode::SUCCESS,
            }
        }
        Err(e) => {
            eprintln!("dmoc: {e}");
            ExitCode::from(1)
        }
    }
}
