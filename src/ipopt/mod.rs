//! Safe driver for Ipopt 3.11.9 (Debian's `coinor-libipopt-dev`, MUMPS), through ipopt-sys.
//!
//! [`IpoptSolver::solve`] runs Ipopt's primal-dual interior-point method on any [`Nlp`].
//! With the problem's exact Hessian when it has one, otherwise with Ipopt's limited-memory
//! quasi-Newton approximation (`hessian_approximation = limited-memory`).
//!
//! Safety and robustness (see [`ffi`]): user callbacks run inside `catch_unwind`; a panic or a
//! NaN/∞ value stops the solve and comes back as [`Error::CallbackPanic`] /
//! [`Error::NonFinite`] naming the callback; an [`crate::nlp::EvalError`] makes Ipopt back
//! off. Sparsity patterns and dimensions are checked before any C call.
//!
//! MUMPS in 3.11.9 is not thread-safe: a process-wide lock serializes all Ipopt solves, so
//! calling `solve` from several threads is safe (but not parallel). Parallelize inside
//! evaluations instead.

mod ffi;

use std::sync::Mutex;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::nlp::validate::{check_problem, CheckedProblem};
use crate::nlp::{EvalCounts, IterCallback, Nlp, Solution, Status, WarmStart};
pub use ffi::OptionValue;

/// Serializes Ipopt solves (MUMPS 3.11.9 keeps global state).
static IPOPT_LOCK: Mutex<()> = Mutex::new(());

/// Which Hessian Ipopt uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HessianMode {
    /// The problem's exact Hessian if it provides one, else limited-memory BFGS.
    #[default]
    Exact,
    /// Limited-memory quasi-Newton even if an exact Hessian exists.
    LimitedMemory,
}

/// Typed common Ipopt options, plus pass-through `key=value` options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IpoptOptions {
    /// Desired relative convergence tolerance (`tol`). Default 1e-8.
    pub tol: f64,
    /// "Acceptable" tolerance (`acceptable_tol`). Default 1e-6.
    pub acceptable_tol: f64,
    /// Maximum number of iterations (`max_iter`). Default 3000.
    pub max_iter: usize,
    /// Maximum CPU time in seconds (`max_cpu_time`). Default: none.
    pub max_cpu_time: Option<f64>,
    /// Exact or limited-memory Hessian.
    pub hessian: HessianMode,
    /// Ipopt's console output level 0..=12 (`print_level`); 0 (silent) by default.
    pub print_level: i32,
    /// Further options as `(name, value)`; values are tried as integer, number, then string.
    pub extra: Vec<(String, String)>,
}

impl Default for IpoptOptions {
    fn default() -> Self {
        IpoptOptions {
            tol: 1e-8,
            acceptable_tol: 1e-6,
            max_iter: 3000,
            max_cpu_time: None,
            hessian: HessianMode::Exact,
            print_level: 0,
            extra: Vec::new(),
        }
    }
}

impl IpoptOptions {
    /// Parse `key=value` and add it to the pass-through options (typed fields are set
    /// directly for `tol`, `max_iter`, `print_level` and `hessian_approximation`).
    pub fn set(&mut self, key_value: &str) -> Result<(), Error> {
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
        match k {
            "tol" => self.tol = v.parse().map_err(|_| bad("expected a number"))?,
            "acceptable_tol" => {
                self.acceptable_tol = v.parse().map_err(|_| bad("expected a number"))?
            }
            "max_iter" => self.max_iter = v.parse().map_err(|_| bad("expected an integer"))?,
            "max_cpu_time" => {
                self.max_cpu_time = Some(v.parse().map_err(|_| bad("expected a number"))?)
            }
            "print_level" => {
                self.print_level = v.parse().map_err(|_| bad("expected an integer"))?
            }
            "hessian_approximation" => {
                self.hessian = match v {
                    "exact" => HessianMode::Exact,
                    "limited-memory" => HessianMode::LimitedMemory,
                    _ => return Err(bad("expected exact or limited-memory")),
                }
            }
            _ => self.extra.push((k.to_string(), v.to_string())),
        }
        Ok(())
    }
}

/// The Ipopt solver with its options.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct IpoptSolver {
    pub options: IpoptOptions,
}

impl IpoptSolver {
    pub fn new(options: IpoptOptions) -> Self {
        IpoptSolver { options }
    }

    /// Solve from the problem's own starting point.
    pub fn solve<P: Nlp + ?Sized>(&self, nlp: &mut P) -> Result<Solution, Error> {
        self.solve_with(nlp, None, None)
    }

    /// Solve with an optional warm start (primal point and multipliers; with multipliers
    /// Ipopt's `warm_start_init_point` is switched on) and an optional per-iteration callback
    /// that can print progress or stop the solve.
    pub fn solve_with<'a, P: Nlp + ?Sized>(
        &self,
        nlp: &'a mut P,
        warm: Option<&'a WarmStart>,
        callback: Option<IterCallback<'a>>,
    ) -> Result<Solution, Error> {
        let start = Instant::now();
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        if n > i32::MAX as usize || m > i32::MAX as usize {
            return Err(Error::InvalidProblem("too many variables for Ipopt".into()));
        }
        let use_hessian = self.options.hessian == HessianMode::Exact;
        let CheckedProblem {
            bounds,
            jacobian: jac,
            hessian: hess,
            x0,
        } = check_problem(nlp, use_hessian, warm)?;
        let has_multipliers = warm.is_some_and(|w| w.constraint_multipliers.is_some());
        let exact_hessian = hess.is_some();

        let _guard = IPOPT_LOCK.lock().unwrap_or_else(|p| p.into_inner());
        let mut handle = ffi::Handle::new::<P>()?;
        let mut options: Vec<(String, OptionValue)> = vec![
            ("sb".into(), OptionValue::Str("yes".into())),
            (
                "print_level".into(),
                OptionValue::Int(self.options.print_level),
            ),
            ("tol".into(), OptionValue::Num(self.options.tol)),
            (
                "acceptable_tol".into(),
                OptionValue::Num(self.options.acceptable_tol),
            ),
            (
                "max_iter".into(),
                OptionValue::Int(self.options.max_iter.min(i32::MAX as usize) as i32),
            ),
        ];
        if let Some(t) = self.options.max_cpu_time {
            options.push(("max_cpu_time".into(), OptionValue::Num(t)));
        }
        if !exact_hessian {
            options.push((
                "hessian_approximation".into(),
                OptionValue::Str("limited-memory".into()),
            ));
        }
        if has_multipliers {
            options.push((
                "warm_start_init_point".into(),
                OptionValue::Str("yes".into()),
            ));
        }
        for (name, value) in &options {
            if !handle.set_option(name, value)? {
                return Err(Error::InvalidOption {
                    name: name.clone(),
                    reason: "rejected by Ipopt".into(),
                });
            }
        }
        for (name, value) in &self.options.extra {
            set_untyped(&mut handle, name, value)?;
        }

        let mut ctx = ffi::Context {
            nlp,
            n,
            m,
            bounds,
            x0,
            warm,
            jac,
            hess,
            counts: EvalCounts::default(),
            fatal: None,
            last_eval_error: None,
            callback,
            user_stopped: false,
            iterations: 0,
        };
        let raw = handle.solve(&mut ctx);
        drop(handle);
        drop(_guard);
        if let Some(e) = ctx.fatal.take() {
            return Err(e);
        }
        let (status, message) = map_status(raw.status, ctx.user_stopped, &ctx.last_eval_error)?;
        let violation = ctx.bounds.max_violation(&raw.x, &raw.g);
        Ok(Solution {
            status,
            objective: raw.objective,
            constraint_violation: violation,
            x: raw.x,
            constraints: raw.g,
            constraint_multipliers: raw.mult_g,
            lower_bound_multipliers: raw.mult_x_l,
            upper_bound_multipliers: raw.mult_x_u,
            iterations: ctx.iterations,
            evaluations: ctx.counts,
            time_s: start.elapsed().as_secs_f64(),
            message,
        })
    }
}

/// Pass-through option: integer, then number, then string.
fn set_untyped(handle: &mut ffi::Handle, name: &str, value: &str) -> Result<(), Error> {
    let mut tries = Vec::new();
    if let Ok(i) = value.parse::<i32>() {
        tries.push(OptionValue::Int(i));
    }
    if let Ok(x) = value.parse::<f64>() {
        tries.push(OptionValue::Num(x));
    }
    tries.push(OptionValue::Str(value.to_string()));
    for t in &tries {
        if handle.set_option(name, t)? {
            return Ok(());
        }
    }
    Err(Error::InvalidOption {
        name: name.into(),
        reason: format!("Ipopt 3.11.9 rejected `{name}={value}` (unknown name or invalid value)"),
    })
}

fn map_status(
    code: i32,
    user_stopped: bool,
    eval_error: &Option<String>,
) -> Result<(Status, String), Error> {
    use ffi::code as c;
    let with_eval = |base: &str| match eval_error {
        Some(e) => format!("{base} (last evaluation error: {e})"),
        None => base.to_string(),
    };
    let s = match code {
        c::SUCCEEDED | c::FEASIBLE_POINT => (Status::Optimal, "optimal solution found".into()),
        c::ACCEPTABLE => (Status::Acceptable, "solved to acceptable level".into()),
        c::INFEASIBLE => (
            Status::Infeasible,
            "converged to a point of local infeasibility".into(),
        ),
        c::DIVERGING => (
            Status::Unbounded,
            "iterates diverge (objective unbounded?)".into(),
        ),
        c::USER_STOP if user_stopped => (Status::UserStop, "stopped by the callback".into()),
        c::USER_STOP => (Status::Failure, "stopped".into()),
        c::MAX_ITER => (Status::MaxIterations, "maximum number of iterations".into()),
        c::MAX_CPU => (Status::MaxIterations, "maximum CPU time".into()),
        c::STEP_TOO_SMALL => (
            Status::Failure,
            with_eval("search direction becomes too small"),
        ),
        c::RESTORATION_FAILED => (Status::Failure, with_eval("restoration phase failed")),
        c::STEP_ERROR => (Status::Failure, with_eval("error in step computation")),
        c::INVALID_NUMBER => (
            Status::EvaluationError,
            with_eval("invalid number in an evaluation"),
        ),
        c::TOO_FEW_DOF => (
            Status::Failure,
            "not enough degrees of freedom (more equalities than variables)".into(),
        ),
        c::INVALID_OPTION => {
            return Err(Error::InvalidOption {
                name: "(one of the options)".into(),
                reason: "Ipopt rejected an option value while initializing".into(),
            })
        }
        c::INVALID_PROBLEM => {
            return Err(Error::Ipopt("invalid problem definition".into()));
        }
        other => (
            Status::Failure,
            with_eval(&format!("Ipopt failure (code {other})")),
        ),
    };
    Ok(s)
}
