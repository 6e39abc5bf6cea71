//! The front's settings live in the leaf [`crate::config`] (shared with the problem-file
//! schema).

pub use crate::config::{HessianChoice, ParetoSettings};
