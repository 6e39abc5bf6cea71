//! How the uncertain objectives ([`crate::objectives`]) are evaluated over the samples, one
//! implementation beside the other:
//!
//! - `groups`: in this process, in fixed groups of `GROUP` samples run in
//!   parallel by rayon (`SampledObjectives`);
//! - [`tree`]: the fixed reduction tree over the groups' partial sums, which makes any split
//!   of the groups (over threads or ranks) give the same bits, and [`SplitObjectives`], the
//!   sweep over a range of groups that a split evaluation is made of;
//! - `mpi` (feature `mpi`): the groups spread over MPI processes (ranks), one machine or
//!   many; [`wire`] holds what crosses between the ranks besides numbers;
//! - `memory`: the memory a sweep keeps, checked against the machine's before a front starts.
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
//!   rank 0: F = root of the fixed tree (sampling/tree.rs)
//!   non-mean measure M: rank 0 forms cⱼ = ∂M/∂Yⱼ from all Yⱼ, broadcasts them, every rank
//!       sends the tree nodes of Σ_{j∈g} cⱼ∇Yⱼ over its block, rank 0 finishes ∇M
//! ```
//!
//! The tree does not depend on `R`, so 1 and `R` ranks give the same bits (on ranks with the
//! same floating-point instructions). A failed sample reaches rank 0 as a
//! [`crate::objectives::SampleError`] naming the sample and the rank. A rank that dies ends
//! the whole job: OpenMPI's launcher tears every rank down within about a second (see
//! docs/cluster.md; front.json is written atomically after every point, so a killed run
//! resumes from it, under any number of ranks). A rank that stops answering (stopped, hung)
//! is given up on after a deadline derived from the measured sweep times, with a floor
//! (`DMOC_MPI_TIMEOUT_S`, 60 s by default): rank 0 names it and ends the run (see the `mpi`
//! module and docs/cluster.md).
//!
//! Without the `mpi` cargo feature, or in a process not started by a launcher (and without
//! `--mpi`), [`ranks`] is 1 and [`wrap`] hands the objectives back unchanged.

pub(crate) mod groups;
pub(crate) mod memory;
#[cfg(feature = "mpi")]
mod mpi;
pub mod tree;
pub mod wire;

pub use tree::SplitObjectives;
pub use wire::{CommLog, CommTiming, Setup, SetupFn, WireProblem};

#[cfg(feature = "mpi")]
pub use mpi::{
    finish, init, rank, ranks, serve, serve_with_stop, timeout_floor, wrap, Unresponsive,
    DEFAULT_TIMEOUT_FLOOR_S, EXIT_UNRESPONSIVE, TIMEOUT_ENV, TIMEOUT_FACTOR,
};

/// Whether this process was started by an MPI launcher (OpenMPI's `mpirun`, Slurm's `srun`
/// with PMI/PMIx, MPICH's Hydra).
pub fn launched() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_RANK", "PMIX_RANK", "PMI_SIZE"]
        .iter()
        .any(|k| std::env::var_os(k).is_some())
}

/// Whether this build can run distributed (the `mpi` feature).
pub const AVAILABLE: bool = cfg!(feature = "mpi");

/// This process's rank as the launcher's environment gives it (OpenMPI's
/// `OMPI_COMM_WORLD_RANK`, PMIx's `PMIX_RANK`, PMI's `PMI_RANK`, Slurm's `SLURM_PROCID` when
/// `srun` started it with a PMI), without starting MPI; `None` outside a launcher. The
/// commands that are not distributed run on rank 0 only and the others exit at once.
pub fn launcher_rank() -> Option<usize> {
    if !launched() {
        return None;
    }
    [
        "OMPI_COMM_WORLD_RANK",
        "PMIX_RANK",
        "PMI_RANK",
        "SLURM_PROCID",
    ]
    .iter()
    .find_map(|k| std::env::var(k).ok()?.trim().parse::<usize>().ok())
}

#[cfg(not(feature = "mpi"))]
mod local {
    use std::sync::Arc;

    use super::{CommLog, SetupFn, SplitObjectives, WireProblem};
    use crate::error::Error;
    use crate::objectives::UncertainObjectives;
    use crate::uncertainty::Samples;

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
        inner: Box<dyn SplitObjectives + 'a>,
        _samples: &'a Samples,
        _problem: Option<&WireProblem>,
        _log: Arc<CommLog>,
    ) -> Result<Box<dyn UncertainObjectives + 'a>, Error> {
        Ok(inner)
    }

    /// A serving rank's loop: there are none without MPI.
    pub fn serve(_setup: &mut SetupFn<'_>) -> Result<(), Error> {
        init()
    }

    /// A serving rank's loop: there are none without MPI.
    pub fn serve_with_stop(
        _setup: &mut SetupFn<'_>,
        _stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    ) -> Result<(), Error> {
        init()
    }
}

#[cfg(not(feature = "mpi"))]
pub use local::{finish, init, rank, ranks, serve, serve_with_stop, wrap};
