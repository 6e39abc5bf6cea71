//! Subcommands of the `dmoc` binary (thin layers over the library).

pub mod ampl;
pub mod bench;
pub mod bench_eval;
pub mod chance;
pub mod check;
pub mod check_samples;
pub mod classes;
pub mod compare;
pub mod hs;
pub mod model;
pub mod ocp;
pub mod pareto;
pub mod progress;
pub mod signals;
pub mod solve;
pub mod study;
pub mod worker;
