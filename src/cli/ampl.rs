//! `dmoc STUB -AMPL`: the AMPL solver protocol (see `dmoc::nl::ampl`). Reached from a hook in
//! `main.rs` before clap parses the command line.

use std::path::Path;
use std::process::ExitCode;

use dmoc::nl::ampl;

/// `true` when the command line is `dmoc STUB -AMPL [...]`.
pub fn wants_ampl(args: &[std::ffi::OsString]) -> bool {
    args.len() >= 3 && args[2] == "-AMPL"
}

pub fn run(args: &[std::ffi::OsString]) -> ExitCode {
    let stub = Path::new(&args[1]);
    let options = std::env::var(ampl::OPTIONS_ENV).unwrap_or_default();
    match ampl::run(stub, &options) {
        Ok(o) => {
            println!("{}", o.message);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("dmoc: {e}");
            ExitCode::from(1)
        }
    }
}
