//! dmoc: discrete mechanics and optimal control under uncertainty.
//!
//! See `ARCHITECTURE.md` for the module map and the data flow.

// All `unsafe` code is in `ipopt::ffi`, the one module allowed to opt out.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod ad;
pub mod app;
pub mod compare;
pub mod config;
pub mod dmoc;
pub mod error;
pub mod hs;
pub mod input;
pub mod ipopt;
pub mod lanes;
pub mod mechanics;
pub mod moo;
pub mod nl;
pub mod nlp;
pub mod objectives;
pub mod problem_file;
pub mod report;
pub mod sampling;
pub mod solver;
pub mod sqp;
pub mod symbolic;
pub mod uncertainty;
pub mod urdf;
pub mod vi;

pub use app::Problem;
pub use error::{Error, Result};

/// Version of the Ipopt library dmoc was built against (read from `IpoptConfig.h`).
pub const IPOPT_VERSION: &str = env!("DMOC_IPOPT_VERSION");
