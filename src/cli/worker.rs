//! A serving rank of a distributed run (`mpirun -n R dmoc pareto …`, ranks 1 … R−1): build
//! the objectives of every setup rank 0 sends (from its problem file) and evaluate this
//! rank's block of the samples until rank 0 ends the run. Nothing is printed or written here.

use std::process::ExitCode;

use dmoc::sampling::SplitObjectives;
use dmoc::sampling::{self, Setup};

pub fn run() -> ExitCode {
    // SIGINT / SIGTERM reach every rank: rank 0 stops the run and then these ranks
    let signals = super::signals::Signals::cooperative().ok();
    let stop = signals.as_ref().map(|s| s.flag.clone());
    let mut setup = |s: &Setup, serve: &mut dyn FnMut(&mut dyn SplitObjectives)| {
        let pf = s
            .problem
            .as_ref()
            .ok_or_else(|| dmoc::Error::Distributed("rank 0 sent no problem file".into()))?
            .problem_file();
        let model = dmoc::app::build(&pf)?;
        let mut obj = model.objectives(&s.samples);
        serve(obj.as_mut());
        Ok(())
    };
    // a sweep under way is abandoned at this rank's own signal (or at the run's deadline,
    // which rank 0 sends with every evaluation)
    let r = sampling::serve_with_stop(&mut setup, stop);
    sampling::finish();
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: rank {}: {e}", sampling::rank());
            ExitCode::from(2)
        }
    }
}
