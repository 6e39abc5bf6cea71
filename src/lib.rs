//! dmoc: discrete mechanics and optimal control under uncertainty.
//!
//! See `ARCHITECTURE.md` for the module map and the data flow.

pub mod ad;
pub mod error;
pub mod ipopt;
pub mod nlp;

pub use error::{Error, Result};
