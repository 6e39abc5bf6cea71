//! Subcommands of the `dmoc` binary (thin layers over the library).

pub mod chance;
pub mod check;
pub mod hs;
pub mod ocp;
pub mod pareto;
pub mod study;
