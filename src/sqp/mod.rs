//! Built-in SQP solver (work in progress).
pub mod qp;
