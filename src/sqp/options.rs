//! Settings of the SQP solver (units in the field docs).

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Dense or sparse linear algebra (see the module docs of [`super`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SqpLinearAlgebra {
    /// Dense for small problems (`max_dense_variables`, `max_dense_constraints`), sparse
    /// otherwise, with the exact Hessian and with BFGS alike (dense BFGS matrix on the dense
    /// path, limited-memory BFGS on the sparse one).
    #[default]
    Auto,
    /// Dense matrices, Goldfarb–Idnani QP.
    Dense,
    /// Sparse KKT systems (faer LDLᵀ), interior-point QP; the exact Hessian or
    /// limited-memory BFGS.
    Sparse,
}

/// Which Hessian the QP subproblems use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SqpHessian {
    /// The problem's exact Hessian of the Lagrangian (regularized to be positive definite)
    /// when it provides one, damped BFGS otherwise.
    #[default]
    Exact,
    /// Damped BFGS even when an exact Hessian exists: a dense matrix on the dense path,
    /// limited-memory (`lbfgs_memory` pairs) on the sparse path.
    Bfgs,
}

/// Options of the SQP solver. Tolerances are dimensionless (scaled as in the module docs)
/// except `constr_viol_tol`, which is in the units of the constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SqpOptions {
    /// Scaled stationarity tolerance. Default `1e-8`.
    pub tol: f64,
    /// Absolute tolerance on the largest constraint violation. Default `1e-8`.
    pub constr_viol_tol: f64,
    /// Scaled complementarity tolerance. Default `1e-8`.
    pub compl_tol: f64,
    /// Tolerance of all three tests for [`crate::nlp::Status::Acceptable`]. Default `1e-6`.
    pub acceptable_tol: f64,
    /// Maximum number of SQP (major) iterations. Default `1000`.
    pub max_iter: usize,
    /// Maximum number of objective evaluations. Default `20000`.
    pub max_evaluations: usize,
    /// Wall-time limit in seconds. Default: none.
    pub max_time_s: Option<f64>,
    /// Exact Hessian or damped BFGS.
    pub hessian: SqpHessian,
    /// Pairs `(s, y)` kept by the limited-memory BFGS of the sparse path (≥ 1). Default `10`.
    pub lbfgs_memory: usize,
    /// Dense or sparse linear algebra; `Auto` (default) chooses by size.
    pub linear_algebra: SqpLinearAlgebra,
    /// With `Auto`: the dense path for at most this many variables (and at most
    /// `max_dense_constraints` constraints), the sparse path beyond. Default `150`, for the
    /// exact Hessian and BFGS alike: with `hessian=bfgs` the sparse limited-memory path was
    /// faster from n = 202 on (CUTE hvycrash 0.16 s vs 0.33 s, genrose n = 500 1.1 s vs a 30 s
    /// time limit, gouldqp3 n = 699 0.12 s vs 4.6 s; the dense `O(n³)` factor and QP per
    /// iteration dominate), on par at n ≈ 100.
    pub max_dense_variables: usize,
    /// With `Auto`: the dense path for at most this many constraints. Default `300`.
    pub max_dense_constraints: usize,
    /// Memory budget of the solver's matrices in MiB: a solve whose estimated memory (dense
    /// matrices, or the sparse KKT factor from the symbolic analysis) exceeds it is refused
    /// before the numeric work. Default `4096`.
    pub memory_budget_mb: f64,
    /// Try a second-order correction when the full step is rejected. Default `true`.
    pub second_order_correction: bool,
    /// Largest l1 penalty of elastic mode, relative to the objective's scale: the cap is
    /// `ν_max = penalty_max · max(1, ‖∇f(x₀)‖_∞)`. Reaching it with no progress on the
    /// infeasibility means [`crate::nlp::Status::Infeasible`]. Default `1e8`.
    pub penalty_max: f64,
    /// Armijo constant `η` of the line search. Default `1e-4`.
    pub armijo: f64,
    /// `0`: silent; `1`: one line per iteration on stderr.
    pub print_level: i32,
}

impl Default for SqpOptions {
    fn default() -> Self {
        SqpOptions {
            tol: 1e-8,
            constr_viol_tol: 1e-8,
            compl_tol: 1e-8,
            acceptable_tol: 1e-6,
            max_iter: 1000,
            max_evaluations: 20000,
            max_time_s: None,
            hessian: SqpHessian::Exact,
            lbfgs_memory: 10,
            linear_algebra: SqpLinearAlgebra::Auto,
            max_dense_variables: 150,
            max_dense_constraints: 300,
            memory_budget_mb: 4096.0,
            second_order_correction: true,
            penalty_max: 1e8,
            armijo: 1e-4,
            print_level: 0,
        }
    }
}

impl SqpOptions {
    /// Parse `key=value` (the field names above; `hessian=exact|bfgs`,
    /// `hessian_approximation=exact|limited-memory` as in Ipopt, `max_time_s=none`).
    /// A rejected value leaves the options unchanged.
    pub fn set(&mut self, key_value: &str) -> Result<(), Error> {
        let mut next = self.clone();
        next.set_unchecked(key_value)?;
        next.validate()?;
        *self = next;
        Ok(())
    }

    fn set_unchecked(&mut self, key_value: &str) -> Result<(), Error> {
        let (k, v) = key_value
            .split_once('=')
            .ok_or_else(|| Error::InvalidOption {
                name: key_value.into(),
                reason: "expected key=value".into(),
            })?;
        let (k, v) = (k.trim(), v.trim());
        let bad = |reason: &str| Error::InvalidOption {
            name: k.into(),
            reason: format!("{reason} (got `{v}`)"),
        };
        let num = || v.parse::<f64>().map_err(|_| bad("expected a number"));
        let int = || v.parse::<usize>().map_err(|_| bad("expected an integer"));
        match k {
            "tol" => self.tol = num()?,
            "constr_viol_tol" => self.constr_viol_tol = num()?,
            "compl_tol" => self.compl_tol = num()?,
            "acceptable_tol" => self.acceptable_tol = num()?,
            "max_iter" => self.max_iter = int()?,
            "max_evaluations" => self.max_evaluations = int()?,
            "max_time_s" | "max_cpu_time" => {
                self.max_time_s = if v == "none" { None } else { Some(num()?) }
            }
            "hessian" | "hessian_approximation" => {
                self.hessian = match v {
                    "exact" => SqpHessian::Exact,
                    "bfgs" | "limited-memory" => SqpHessian::Bfgs,
                    _ => return Err(bad("expected exact or bfgs")),
                }
            }
            "linear_algebra" => {
                self.linear_algebra = match v {
                    "auto" => SqpLinearAlgebra::Auto,
                    "dense" => SqpLinearAlgebra::Dense,
                    "sparse" => SqpLinearAlgebra::Sparse,
                    _ => return Err(bad("expected auto, dense or sparse")),
                }
            }
            "memory_budget_mb" => self.memory_budget_mb = num()?,
            "lbfgs_memory" | "limited_memory_max_history" => self.lbfgs_memory = int()?,
            "max_dense_variables" => self.max_dense_variables = int()?,
            "max_dense_constraints" => self.max_dense_constraints = int()?,
            "second_order_correction" => {
                self.second_order_correction = match v {
                    "yes" | "true" | "1" => true,
                    "no" | "false" | "0" => false,
                    _ => return Err(bad("expected yes or no")),
                }
            }
            "penalty_max" => self.penalty_max = num()?,
            "armijo" => self.armijo = num()?,
            "print_level" => {
                self.print_level = v.parse().map_err(|_| bad("expected an integer"))?
            }
            _ => {
                return Err(Error::InvalidOption {
                    name: k.into(),
                    reason: "unknown SQP option".into(),
                })
            }
        }
        Ok(())
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        let positive = [
            ("tol", self.tol),
            ("constr_viol_tol", self.constr_viol_tol),
            ("compl_tol", self.compl_tol),
            ("acceptable_tol", self.acceptable_tol),
            ("penalty_max", self.penalty_max),
            ("memory_budget_mb", self.memory_budget_mb),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::InvalidOption {
                    name: name.into(),
                    reason: format!("must be a positive number (got {v})"),
                });
            }
        }
        if self.lbfgs_memory == 0 {
            return Err(Error::InvalidOption {
                name: "lbfgs_memory".into(),
                reason: "must be at least 1".into(),
            });
        }
        if !(self.armijo > 0.0 && self.armijo < 0.5) {
            return Err(Error::InvalidOption {
                name: "armijo".into(),
                reason: format!("must be in (0, 0.5) (got {})", self.armijo),
            });
        }
        Ok(())
    }
}
