//! Safe driver for Ipopt 3.11.9 (Debian's `coinor-libipopt-dev`, MUMPS), through ipopt-sys.
//!
//! [`IpoptSolver::solve`] runs Ipopt's primal-dual interior-point method on any [`Nlp`].
//! With the problem's exact Hessian when it has one, otherwise with Ipopt's limited-memory
//! quasi-Newton approximation (`hessian_approximation = limited-memory`).
//!
//! Safety and robustness (see the `ffi` module): user callbacks run inside `catch_unwind`; a panic or a
//! NaN/∞ value stops the solve and comes back as [`Error::CallbackPanic`] /
//! [`Error::NonFinite`] naming the callback; an [`crate::nlp::EvalError`] makes Ipopt back
//! off. Sparsity patterns and dimensions are checked before any C call.
//!
//! Options are checked in Rust before
//! any C call ([`IpoptOptions::validate`]; [`IpoptOptions::builder`] builds checked options),
//! and every size and index is converted to Ipopt's 32-bit index with a check.
//!
//! MUMPS in 3.11.9 is not thread-safe: a process-wide lock serializes all Ipopt solves, so
//! calling `solve` from several threads is safe (but not parallel). Parallelize inside
//! evaluations instead. A solve started from inside a callback of a running solve on the same
//! thread returns [`Error::ReentrantIpopt`] instead of deadlocking on that lock. (A callback
//! that starts a solve on *another* thread and waits for it still deadlocks: the lock cannot
//! tell that thread from an independent caller.)

#[allow(unsafe_code)]
mod ffi;

use std::cell::Cell;
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::nlp::validate::{check_problem, CheckedProblem};
use crate::nlp::{EvalCounts, IterCallback, Nlp, Solution, Status, WarmStart};
pub use ffi::OptionValue;

/// Serializes Ipopt solves (MUMPS 3.11.9 keeps global state).
static IPOPT_LOCK: Mutex<()> = Mutex::new(());

thread_local! {
    /// This thread is inside an Ipopt solve (holds [`IPOPT_LOCK`]).
    static IN_SOLVE: Cell<bool> = const { Cell::new(false) };
}

/// The right to run Ipopt: the process-wide lock plus this thread's in-solve mark, both
/// released on drop (also when a callback panics).
struct SolveLock {
    _lock: MutexGuard<'static, ()>,
}

impl SolveLock {
    /// Take the lock, or [`Error::ReentrantIpopt`] if this thread already holds it (a callback
    /// of a running solve): locking again would deadlock.
    fn acquire() -> Result<SolveLock, Error> {
        if IN_SOLVE.with(Cell::get) {
            return Err(Error::ReentrantIpopt);
        }
        let lock = IPOPT_LOCK.lock().unwrap_or_else(|p| p.into_inner());
        IN_SOLVE.with(|f| f.set(true));
        Ok(SolveLock { _lock: lock })
    }
}

impl Drop for SolveLock {
    fn drop(&mut self) {
        IN_SOLVE.with(|f| f.set(false));
    }
}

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
///
/// Build checked options with [`IpoptOptions::builder`]; [`IpoptSolver`] checks them again
/// ([`IpoptOptions::validate`]) before every solve, since the fields are public.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IpoptOptions {
    /// Desired relative convergence tolerance (`tol`, dimensionless, > 0). Default 1e-8.
    pub tol: f64,
    /// "Acceptable" tolerance (`acceptable_tol`, dimensionless, > 0). Default 1e-6.
    pub acceptable_tol: f64,
    /// Maximum number of iterations (`max_iter`, at most `i32::MAX`). Default 3000.
    pub max_iter: usize,
    /// Maximum CPU time in seconds (`max_cpu_time`, > 0). Default: none.
    pub max_cpu_time: Option<f64>,
    /// Exact or limited-memory Hessian.
    pub hessian: HessianMode,
    /// Ipopt's console output level 0..=12 (`print_level`); 0 (silent) by default.
    pub print_level: i32,
    /// Further options as `(name, value)`; values are tried as integer, number, then string.
    /// Names are Ipopt option names (letters, digits, `_`), not the typed fields above.
    pub extra: Vec<(String, String)>,
}

/// Ipopt options that have a typed field in [`IpoptOptions`].
const TYPED: &[&str] = &[
    "tol",
    "acceptable_tol",
    "max_iter",
    "max_cpu_time",
    "hessian_approximation",
    "print_level",
];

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
    /// directly for `tol`, `acceptable_tol`, `max_iter`, `max_cpu_time`, `print_level` and
    /// `hessian_approximation`). A rejected value leaves the options unchanged.
    pub fn set(&mut self, key_value: &str) -> Result<(), Error> {
        let mut next = self.clone();
        next.set_unchecked(key_value)?;
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Check every option: positive finite tolerances and time limit, `max_iter` within
    /// Ipopt's integer range, `print_level` in 0..=12, pass-through names well formed and
    /// not shadowing a typed field, no NUL bytes. Names Ipopt itself does not know are found
    /// only when a solve hands them over.
    pub fn validate(&self) -> Result<(), Error> {
        let invalid = |name: &str, reason: String| {
            Err(Error::InvalidOption {
                name: name.into(),
                reason,
            })
        };
        for (name, v) in [("tol", self.tol), ("acceptable_tol", self.acceptable_tol)] {
            if !(v > 0.0 && v.is_finite()) {
                return invalid(name, format!("must be a positive number (got {v})"));
            }
        }
        if let Some(t) = self.max_cpu_time {
            if !(t > 0.0 && t.is_finite()) {
                return invalid(
                    "max_cpu_time",
                    format!("must be a positive number of seconds (got {t})"),
                );
            }
        }
        if i32::try_from(self.max_iter).is_err() {
            return invalid(
                "max_iter",
                format!("must be at most {} (got {})", i32::MAX, self.max_iter),
            );
        }
        if !(0..=12).contains(&self.print_level) {
            return invalid(
                "print_level",
                format!("must be in 0..=12 (got {})", self.print_level),
            );
        }
        for (name, value) in &self.extra {
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return invalid(
                    name,
                    "an Ipopt option name has only letters, digits and `_`".into(),
                );
            }
            if TYPED.contains(&name.as_str()) {
                return invalid(
                    name,
                    "has a typed field in IpoptOptions; set that instead".into(),
                );
            }
            if value.is_empty() || value.contains('\0') {
                return invalid(name, format!("empty value or NUL byte in `{value}`"));
            }
        }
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
    /// The options of every solve.
    pub options: IpoptOptions,
}

impl IpoptSolver {
    /// The solver with `options`.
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
        self.options.validate()?;
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        let (n_c, m_c) = (
            ffi::c_index("number of variables", n)?,
            ffi::c_index("number of constraints", m)?,
        );
        let max_iter = ffi::c_index("max_iter", self.options.max_iter)?;
        let use_hessian = self.options.hessian == HessianMode::Exact;
        let CheckedProblem {
            bounds,
            jacobian,
            hessian,
            x0,
        } = check_problem(nlp, use_hessian, warm)?;
        let jac = ffi::IndexPattern::new("Jacobian", &jacobian)?;
        let hess = match &hessian {
            Some(h) => Some(ffi::IndexPattern::new("Hessian", h)?),
            None => None,
        };
        let has_multipliers = warm.is_some_and(|w| w.constraint_multipliers.is_some());
        let exact_hessian = hess.is_some();

        let lock = SolveLock::acquire()?;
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
            ("max_iter".into(), OptionValue::Int(max_iter)),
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
            n_c,
            m_c,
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
        drop(lock);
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
