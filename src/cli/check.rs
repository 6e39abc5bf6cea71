//! `dmoc check PROBLEM`: compare a problem's derivatives with central differences.

use std::process::ExitCode;

use dmoc::hs;
use dmoc::nlp::{check_derivatives, CheckOptions};

#[derive(clap::Args)]
pub struct Args {
    /// A built-in problem name (see `dmoc hs`) or an AMPL `.nl` file.
    problem: String,
    /// Relative finite-difference step.
    #[arg(long, default_value_t = 1e-6)]
    step: f64,
    /// Error tolerance for an entry to pass.
    #[arg(long, default_value_t = 1e-6)]
    tolerance: f64,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    // a zero step would divide by zero and blame the derivatives
    if !(a.step > 0.0 && a.step.is_finite() && a.step < 1.0) {
        anyhow::bail!(
            "--step must be a relative step in (0, 1), e.g. 1e-6 (got {})",
            a.step
        );
    }
    if !(a.tolerance > 0.0 && a.tolerance.is_finite()) {
        anyhow::bail!("--tolerance must be positive (got {})", a.tolerance);
    }
    let opts = CheckOptions {
        step: a.step,
        tolerance: a.tolerance,
        ..Default::default()
    };
    if a.problem.ends_with(".nl") {
        let mut nlp = dmoc::nl::load(std::path::Path::new(&a.problem), &Default::default())?;
        for w in &nlp.warnings {
            eprintln!("warning: {w}");
        }
        let report = check_derivatives(&mut nlp, None, &opts)?;
        print!("{}: {report}", a.problem);
        return Ok(if report.passed() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        });
    }
    let Some(mut nlp) = hs::by_name(&a.problem) else {
        anyhow::bail!(
            "unknown problem `{}` (try `dmoc hs` for the list)",
            a.problem
        );
    };
    let report = check_derivatives(&mut nlp, None, &opts)?;
    print!("{}: {report}", a.problem);
    Ok(if report.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
