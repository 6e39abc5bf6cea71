//! Checked settings builders for both solvers, in the style of Clarabel's
//! `DefaultSettingsBuilder`: start from the defaults, set what differs, and `build()` checks
//! everything at once.
//!
//! ```
//! use dmoc::ipopt::IpoptOptions;
//! use dmoc::sqp::SqpOptions;
//!
//! let ipopt = IpoptOptions::builder().tol(1e-10).max_iter(200usize).max_cpu_time(30.0).build()?;
//! let sqp = SqpOptions::builder().tol(1e-9).max_time_s(30.0).build()?;
//! assert!(IpoptOptions::builder().tol(-1.0).build().is_err());
//! # Ok::<(), dmoc::Error>(())
//! ```
//!
//! Setters take anything that converts into the field's type, so an optional limit is set
//! with its value (`max_cpu_time(30.0)`) or cleared with `None`. The rules are the options'
//! own `validate` ([`IpoptOptions::validate`], and the SQP options' checks, which
//! [`SqpOptions::set`] applies too); the first rule broken is returned as
//! [`Error::InvalidOption`] naming the option.

use crate::error::Error;
use crate::ipopt::{HessianMode, IpoptOptions};
use crate::sqp::{SqpHessian, SqpLinearAlgebra, SqpOptions};

/// A builder type with one setter per listed field and a checking `build()`.
macro_rules! settings_builder {
    (
        $(#[$meta:meta])*
        $builder:ident for $options:ident {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct $builder {
            options: $options,
        }

        impl $builder {
            $(
                $(#[$fmeta])*
                pub fn $field(mut self, value: impl Into<$ty>) -> Self {
                    self.options.$field = value.into();
                    self
                }
            )*

            /// The options, if every one is valid; else the first invalid one.
            pub fn build(self) -> Result<$options, Error> {
                self.options.validate()?;
                Ok(self.options)
            }
        }

        impl $options {
            /// A builder starting from the defaults.
            pub fn builder() -> $builder {
                $builder::default()
            }
        }
    };
}

settings_builder! {
    /// Builds checked [`IpoptOptions`] (see the field docs there for units and defaults).
    IpoptOptionsBuilder for IpoptOptions {
        /// Relative convergence tolerance `tol` (> 0).
        tol: f64,
        /// `acceptable_tol` (> 0).
        acceptable_tol: f64,
        /// Iteration limit (at most `i32::MAX`).
        max_iter: usize,
        /// CPU-time limit in seconds (> 0), or `None`.
        max_cpu_time: Option<f64>,
        /// Exact or limited-memory Hessian.
        hessian: HessianMode,
        /// Console output level 0..=12.
        print_level: i32,
    }
}

impl IpoptOptionsBuilder {
    /// A pass-through Ipopt option `name = value` (tried as integer, number, then string).
    pub fn option(mut self, name: &str, value: &str) -> Self {
        self.options.extra.push((name.into(), value.into()));
        self
    }
}

settings_builder! {
    /// Builds checked [`SqpOptions`] (see the field docs there for units and defaults).
    SqpOptionsBuilder for SqpOptions {
        /// Scaled stationarity tolerance (> 0).
        tol: f64,
        /// Absolute constraint-violation tolerance, in the constraints' units (> 0).
        constr_viol_tol: f64,
        /// Scaled complementarity tolerance (> 0).
        compl_tol: f64,
        /// Tolerance of all three tests for `Acceptable` (> 0).
        acceptable_tol: f64,
        /// Iteration limit.
        max_iter: usize,
        /// Objective-evaluation limit.
        max_evaluations: usize,
        /// Wall-time limit in seconds, or `None`.
        max_time_s: Option<f64>,
        /// Exact Hessian or damped BFGS.
        hessian: SqpHessian,
        /// Pairs of the limited-memory BFGS of the sparse path (≥ 1).
        lbfgs_memory: usize,
        /// Dense, sparse or automatic linear algebra.
        linear_algebra: SqpLinearAlgebra,
        /// With `Auto`: the dense path up to this many variables.
        max_dense_variables: usize,
        /// With `Auto`: the dense path up to this many constraints.
        max_dense_constraints: usize,
        /// Memory budget of the solver's matrices in MiB (> 0).
        memory_budget_mb: f64,
        /// Second-order correction on a rejected full step.
        second_order_correction: bool,
        /// Largest l1 penalty, relative to the objective's scale (> 0).
        penalty_max: f64,
        /// Armijo constant, in (0, 0.5).
        armijo: f64,
        /// `0` silent, `1` one line per iteration.
        print_level: i32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rejected(r: Result<impl std::fmt::Debug, Error>) -> String {
        match r {
            Err(Error::InvalidOption { name, .. }) => name,
            other => panic!("expected an invalid option, got {other:?}"),
        }
    }

    #[test]
    fn ipopt_builder_sets_and_checks() {
        let o = IpoptOptions::builder()
            .tol(1e-10)
            .max_iter(50usize)
            .max_cpu_time(2.5)
            .hessian(HessianMode::LimitedMemory)
            .option("mu_init", "1e-5")
            .build()
            .unwrap();
        assert_eq!(
            (o.tol, o.max_iter, o.max_cpu_time, o.hessian),
            (1e-10, 50, Some(2.5), HessianMode::LimitedMemory)
        );
        assert_eq!(o.extra, [("mu_init".to_string(), "1e-5".to_string())]);
        assert_eq!(
            IpoptOptions::builder().build().unwrap(),
            IpoptOptions::default()
        );
        let b = IpoptOptions::builder;
        assert_eq!(rejected(b().tol(0.0).build()), "tol");
        assert_eq!(
            rejected(b().acceptable_tol(f64::NAN).build()),
            "acceptable_tol"
        );
        assert_eq!(rejected(b().max_cpu_time(-1.0).build()), "max_cpu_time");
        assert_eq!(rejected(b().max_iter(1usize << 40).build()), "max_iter");
        assert_eq!(rejected(b().print_level(13).build()), "print_level");
        assert_eq!(rejected(b().option("tol", "1").build()), "tol");
        assert_eq!(rejected(b().option("bad name", "1").build()), "bad name");
        assert_eq!(rejected(b().option("mu_init", "").build()), "mu_init");
    }

    #[test]
    fn ipopt_set_checks_and_leaves_options_unchanged_on_error() {
        let mut o = IpoptOptions::default();
        o.set("max_cpu_time=10").unwrap();
        assert_eq!(o.max_cpu_time, Some(10.0));
        assert!(o.set("tol=-1").is_err());
        assert!(o.set("print_level=99").is_err());
        assert_eq!(o.tol, 1e-8);
        assert_eq!(o.print_level, 0);
    }

    #[test]
    fn sqp_builder_sets_and_checks() {
        let o = SqpOptions::builder()
            .tol(1e-9)
            .max_time_s(3.0)
            .hessian(SqpHessian::Bfgs)
            .build()
            .unwrap();
        assert_eq!(
            (o.tol, o.max_time_s, o.hessian),
            (1e-9, Some(3.0), SqpHessian::Bfgs)
        );
        assert_eq!(
            SqpOptions::builder().build().unwrap(),
            SqpOptions::default()
        );
        assert_eq!(rejected(SqpOptions::builder().tol(-1.0).build()), "tol");
        assert_eq!(
            rejected(SqpOptions::builder().armijo(0.7).build()),
            "armijo"
        );
        let o = SqpOptions::builder()
            .linear_algebra(SqpLinearAlgebra::Sparse)
            .lbfgs_memory(4usize)
            .max_dense_variables(10usize)
            .build()
            .unwrap();
        assert_eq!(
            (o.linear_algebra, o.lbfgs_memory, o.max_dense_variables),
            (SqpLinearAlgebra::Sparse, 4, 10)
        );
        assert_eq!(
            rejected(SqpOptions::builder().lbfgs_memory(0usize).build()),
            "lbfgs_memory"
        );
        assert_eq!(
            rejected(SqpOptions::builder().memory_budget_mb(0.0).build()),
            "memory_budget_mb"
        );
    }
}
