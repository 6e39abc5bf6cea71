//! What crosses between the ranks of a distributed run besides numbers: the setup every
//! serving rank builds its objectives from, and the communication cost rank 0 records.

use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::tree::SplitObjectives;
use crate::problem_file::ProblemFile;
use crate::uncertainty::Samples;

/// Communication cost of the distributed evaluations of one set of objectives.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CommTiming {
    /// Distributed evaluations (a non-mean measure's gradient pass counts with its sweep).
    pub evaluations: usize,
    /// Wall time of those evaluations on rank 0 (s).
    pub wall_s: f64,
    /// Of it, the time beyond the slowest rank's own sweep: broadcasts, reductions, waiting
    /// (s).
    pub communication_s: f64,
    /// The largest rank sweep time summed over the evaluations (s).
    pub compute_s: f64,
}

impl CommTiming {
    /// Mean communication time per evaluation (s).
    pub fn per_evaluation_s(&self) -> f64 {
        self.communication_s / self.evaluations.max(1) as f64
    }
}

/// A [`CommTiming`] that rank 0's objectives add to while the caller reads it (shared through
/// an `Arc` by the objectives and whoever reports on them, e.g. a [`crate::app::Problem`]).
#[derive(Debug, Default)]
pub struct CommLog(Mutex<CommTiming>);

impl CommLog {
    /// The cost so far.
    pub fn get(&self) -> CommTiming {
        *self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One evaluation of `wall_s` seconds on rank 0, `compute_s` of them the slowest rank's
    /// own sweep.
    pub fn add(&self, wall_s: f64, compute_s: f64) {
        let mut t = self.0.lock().unwrap_or_else(|e| e.into_inner());
        t.evaluations += 1;
        t.wall_s += wall_s;
        t.compute_s += compute_s;
        t.communication_s += (wall_s - compute_s).max(0.0);
    }
}

/// What the serving ranks need to build the objectives rank 0 evaluates: the problem file
/// (when the run has one; a program written against the library brings its own model) and
/// the sample set.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Setup {
    /// The problem file of the run, if it has one.
    pub problem: Option<WireProblem>,
    /// The samples of the run.
    pub samples: Samples,
}

/// How a serving rank builds the objectives of a [`Setup`]: it calls its second argument with
/// them (and returns why it could not).
pub type SetupFn<'s> =
    dyn FnMut(&Setup, &mut dyn FnMut(&mut dyn SplitObjectives)) -> Result<(), crate::Error> + 's;

/// A problem file with the fields its serialized form leaves out.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WireProblem {
    origin: String,
    base_dir: Option<std::path::PathBuf>,
    file: ProblemFile,
}

impl WireProblem {
    /// The problem file as it will be rebuilt on the serving ranks.
    pub fn new(pf: &ProblemFile) -> Self {
        WireProblem {
            origin: pf.origin.clone(),
            base_dir: pf.base_dir.clone(),
            file: pf.clone(),
        }
    }

    /// The problem file as rank 0 had it.
    pub fn problem_file(&self) -> ProblemFile {
        let mut pf = self.file.clone();
        pf.origin = self.origin.clone();
        pf.base_dir = self.base_dir.clone();
        pf
    }
}
