//! dmoc: discrete mechanics and optimal control under uncertainty.
//!
//! See `ARCHITECTURE.md` for the module map and the data flow.

pub mod ad;
pub mod error;
pub mod hs;
pub mod ipopt;
pub mod nl;
pub mod nlp;
pub mod solver;

pub use error::{Error, Result};

/// Version of the Ipopt library dmoc was built against (read from `IpoptConfig.h`).
pub const IPOPT_VERSION: &str = env!("DMOC_IPOPT_VERSION");
