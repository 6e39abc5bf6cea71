//! The sample sweep spread over MPI processes (ranks), one machine or many.
//!
//! Under an MPI launcher (`mpirun -n R`, `srun`), rank 0 runs the optimizer and owns every
//! output; ranks `1 … R−1` serve evaluations. The `n_g = ⌈n/32⌉` sample groups are cut into
//! `R` contiguous blocks, rank `r` taking `[r·n_g/R, (r+1)·n_g/R)`. One evaluation at `u`:
//!
//! ```text
//!   rank 0 ──broadcast (u, level, measure[, weights c_j])──▶ every rank
//!   every rank: predictor centre and probes at u (same data, same result), then its block:
//!       leaves ℓ_g = [Σ_{j∈g} wⱼYⱼ, ∇, 2Σ wⱼRⱼᵀRⱼ]   reduced to the maximal tree nodes of the block
//!   every rank ──node sums (and Yⱼ of the block for a non-mean measure)──▶ rank 0
//!   rank 0: F = root of the fixed tree (moo/partial.rs)
//!   non-mean measure M: rank 0 forms cⱼ = ∂M/∂Yⱼ from all Yⱼ, broadcasts them, every rank
//!       sends the tree nodes of Σ_{j∈g} cⱼ∇Yⱼ over its block, rank 0 finishes ∇M
//! ```
//!
//! The tree does not depend on `R`, so 1 and `R` ranks give the same bits (on ranks with the
//! same floating-point instructions). A failed sample reaches rank 0 as a
//! [`crate::moo::SampleError`] naming the sample and the rank. A rank that dies ends the whole
//! job: OpenMPI's launcher tears every rank down within about a second (see docs/cluster.md;
//! front.json is written atomically after every point, so a killed run resumes from it, under
//! any number of ranks).
//!
//! Without the `mpi` cargo feature, or in a process not started by a launcher (and without
//! `--mpi`), [`ranks`] is 1 and [`wrap`] hands the objectives back unchanged.

#[cfg(feature = "mpi")]
mod world;

use std::sync::Mutex;

use serde::{Deserialize, Serialize};

#[cfg(not(feature = "mpi"))]
use crate::error::Error;
#[cfg(not(feature = "mpi"))]
use crate::moo::UncertainObjectives;
use crate::problem_file::ProblemFile;
use crate::uncertainty::Samples;

#[cfg(feature = "mpi")]
pub use world::{finish, init, rank, ranks, serve, wrap};

/// Whether this process was started by an MPI launcher (OpenMPI's `mpirun`, Slurm's `srun`
/// with PMI/PMIx, MPICH's Hydra).
pub fn launched() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_RANK", "PMIX_RANK", "PMI_SIZE"]
        .iter()
        .any(|k| std::env::var_os(k).is_some())
}

/// Whether this build can run distributed (the `mpi` feature).
pub const AVAILABLE: bool = cfg!(feature = "mpi");

/// Communication cost of the distributed evaluations of this process so far.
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

static TIMING: Mutex<CommTiming> = Mutex::new(CommTiming {
    evaluations: 0,
    wall_s: 0.0,
    communication_s: 0.0,
    compute_s: 0.0,
});

/// The communication cost so far (zero in a one-process run).
pub fn timing() -> CommTiming {
    *TIMING.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
fn add_timing(wall_s: f64, compute_s: f64) {
    let mut t = TIMING.lock().unwrap_or_else(|e| e.into_inner());
    t.evaluations += 1;
    t.wall_s += wall_s;
    t.compute_s += compute_s;
    t.communication_s += (wall_s - compute_s).max(0.0);
}

/// What the serving ranks need to build the objectives rank 0 evaluates: the problem file
/// (when the run has one; a program written against the library brings its own model) and
/// the sample set.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Setup {
    pub problem: Option<WireProblem>,
    pub samples: Samples,
}

/// How a serving rank builds the objectives of a [`Setup`]: it calls its second argument with
/// them (and returns why it could not).
pub type SetupFn<'s> = dyn FnMut(&Setup, &mut dyn FnMut(&mut dyn crate::moo::UncertainObjectives)) -> Result<(), String>
    + 's;

/// A problem file with the fields its serialized form leaves out.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WireProblem {
    pub origin: String,
    pub base_dir: Option<std::path::PathBuf>,
    pub file: ProblemFile,
}

impl WireProblem {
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

static PROBLEM: Mutex<Option<WireProblem>> = Mutex::new(None);

/// The problem file the serving ranks build their model from (set by the command line
/// before a run; [`wrap`] sends it along).
pub fn set_problem(pf: &ProblemFile) {
    *PROBLEM.lock().unwrap_or_else(|e| e.into_inner()) = Some(WireProblem::new(pf));
}

#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
fn problem() -> Option<WireProblem> {
    PROBLEM.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

#[cfg(not(feature = "mpi"))]
mod local {
    use super::*;

    /// Number of ranks of the run (1: this build has no MPI).
    pub fn ranks() -> usize {
        1
    }

    /// This process's rank (0).
    pub fn rank() -> usize {
        0
    }

    /// MPI is not available in this build.
    pub fn init() -> Result<(), Error> {
        Err(Error::Distributed(
            "this dmoc was built without MPI (build with `--features mpi`, as `make build` does)"
                .into(),
        ))
    }

    /// Nothing to finish without MPI.
    pub fn finish() {}

    /// The objectives unchanged (one process).
    pub fn wrap<'a>(
        inner: Box<dyn UncertainObjectives + 'a>,
        _samples: &'a Samples,
    ) -> Result<Box<dyn UncertainObjectives + 'a>, Error> {
        Ok(inner)
    }

    /// A serving rank's loop: there are none without MPI.
    pub fn serve(_setup: &mut SetupFn<'_>) -> Result<(), Error> {
        init()
    }
}

#[cfg(not(feature = "mpi"))]
pub use local::{finish, init, rank, ranks, serve, wrap};
