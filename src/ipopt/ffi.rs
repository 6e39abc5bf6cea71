//! The only place in dmoc with `unsafe` code: the C callbacks handed to Ipopt (through
//! ipopt-sys's `cnlp` C wrapper) and the owned problem handle.
//!
//! Invariants the rest of the crate relies on:
//! - every callback runs the user's code inside `catch_unwind`; a panic, a non-finite value or
//!   a wrong-length output is recorded in [`Context::fatal`] and reported as a failed
//!   evaluation, and the intermediate callback then stops the solve;
//! - sparsity indices were validated in Rust ([`crate::nlp::Pattern::validate`]) and every
//!   size and index converted to Ipopt's 32-bit `Index` with a check ([`IndexPattern`],
//!   [`c_index`]) before the solve, so the structure arrays written here are in range;
//! - every slice built from a C pointer has the length Ipopt announced, checked against the
//!   sizes this problem reported;

use std::ffi::CString;
use std::os::raw::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};

use ipopt_sys as sys;

use crate::error::{panic_message, Error};
use crate::nlp::{Bounds, EvalCounts, IterCallback, IterInfo, Nlp, Pattern, WarmStart};

/// Ipopt treats bounds beyond ±1e19 as infinite (`nlp_lower_bound_inf`).
const IPOPT_INF: f64 = 1e20;

/// Ipopt's index type (`int`).
pub(super) type Index = sys::CNLP_Index;

/// `v` as an Ipopt index, or an error naming `what` when it does not fit.
pub(super) fn c_index(what: &str, v: usize) -> Result<Index, Error> {
    Index::try_from(v).map_err(|_| {
        Error::InvalidProblem(format!(
            "{what} = {v} exceeds Ipopt's index range (at most {})",
            Index::MAX
        ))
    })
}

/// A validated sparsity pattern as Ipopt's zero-based index arrays.
pub(super) struct IndexPattern {
    rows: Vec<Index>,
    cols: Vec<Index>,
    nnz: Index,
}

impl IndexPattern {
    /// Convert `p` (already validated: indices inside its shape) with checked conversions.
    pub(super) fn new(what: &str, p: &Pattern) -> Result<IndexPattern, Error> {
        let convert = |v: &[usize]| -> Result<Vec<Index>, Error> {
            v.iter().map(|&i| c_index(what, i)).collect()
        };
        Ok(IndexPattern {
            rows: convert(&p.rows)?,
            cols: convert(&p.cols)?,
            nnz: c_index(&format!("number of {what} entries"), p.nnz())?,
        })
    }

    fn len(&self) -> usize {
        self.rows.len()
    }
}

/// Everything the callbacks need, reached through Ipopt's `user_data` pointer.
pub(super) struct Context<'a, P: Nlp + ?Sized> {
    pub nlp: &'a mut P,
    pub n: usize,
    pub m: usize,
    /// `n` and `m` as Ipopt indices (checked).
    pub n_c: Index,
    pub m_c: Index,
    pub bounds: Bounds,
    pub x0: Vec<f64>,
    pub warm: Option<&'a WarmStart>,
    pub jac: IndexPattern,
    pub hess: Option<IndexPattern>,
    pub counts: EvalCounts,
    /// First panic or non-finite value from user code; stops the solve.
    pub fatal: Option<Error>,
    /// Last recoverable evaluation error (Ipopt backs off from it).
    pub last_eval_error: Option<String>,
    pub callback: Option<IterCallback<'a>>,
    pub user_stopped: bool,
    pub iterations: usize,
}

impl<P: Nlp + ?Sized> Context<'_, P> {
    /// Run `f` (user code) guarded: panics and errors become `false` for Ipopt.
    fn guard(
        &mut self,
        name: &'static str,
        f: impl FnOnce(&mut Self) -> Result<(), Guarded>,
    ) -> sys::CNLP_Bool {
        if self.fatal.is_some() {
            return 0;
        }
        match catch_unwind(AssertUnwindSafe(|| f(self))) {
            Ok(Ok(())) => 1,
            Ok(Err(Guarded::Eval(msg))) => {
                self.last_eval_error = Some(format!("{name}: {msg}"));
                0
            }
            Ok(Err(Guarded::Fatal(e))) => {
                self.fatal = Some(e);
                0
            }
            Err(payload) => {
                self.fatal = Some(Error::CallbackPanic {
                    callback: name,
                    message: panic_message(payload.as_ref()),
                });
                0
            }
        }
    }
}

/// Why a guarded callback failed.
enum Guarded {
    /// Recoverable: the point cannot be evaluated.
    Eval(String),
    /// Stops the solve.
    Fatal(Error),
}

fn finite(callback: &'static str, v: &[f64]) -> Result<(), Guarded> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Guarded::Fatal(Error::NonFinite {
            callback,
            index,
            value: v[index],
        })),
    }
}

fn length(callback: &'static str, expected: usize, got: Index) -> Result<usize, Guarded> {
    match usize::try_from(got) {
        Ok(g) if g == expected => Ok(expected),
        _ => Err(Guarded::Fatal(Error::Dimension {
            what: format!("Ipopt's `{callback}` arguments (got {got})"),
            expected,
            got: usize::try_from(got).unwrap_or(0),
        })),
    }
}

fn eval_err(e: crate::nlp::EvalError) -> Guarded {
    Guarded::Eval(e.message().to_string())
}

/// A slice over `len` values at `p`; empty when `len == 0` (C may pass null then).
///
/// # Safety
/// When `len > 0`, `p` must point to `len` initialized values valid for `'a`.
unsafe fn slice<'a, T>(p: *const T, len: usize) -> &'a [T] {
    if len == 0 || p.is_null() {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// Mutable variant of [`slice`].
///
/// # Safety
/// When `len > 0`, `p` must point to `len` writable values valid for `'a`, not aliased.
unsafe fn slice_mut<'a, T>(p: *mut T, len: usize) -> &'a mut [T] {
    if len == 0 || p.is_null() {
        &mut []
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }
}

/// # Safety
/// `user_data` must be the `Context<P>` passed to `cnlp_solve` for this problem.
unsafe fn ctx<'c, P: Nlp + ?Sized>(user_data: sys::CNLP_UserDataPtr) -> &'c mut Context<'c, P> {
    // SAFETY: `solve` passes a pointer to a live `Context<P>` that outlives `cnlp_solve`, and
    // Ipopt calls the callbacks sequentially from the solving thread, so no aliasing occurs.
    unsafe { &mut *(user_data as *mut Context<'c, P>) }
}

unsafe extern "C" fn sizes<P: Nlp + ?Sized>(
    n: *mut sys::CNLP_Index,
    m: *mut sys::CNLP_Index,
    nnz_jac: *mut sys::CNLP_Index,
    nnz_hess: *mut sys::CNLP_Index,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`; the out-pointers are valid per the cnlp API.
    unsafe {
        let c = ctx::<P>(user_data);
        *n = c.n_c;
        *m = c.m_c;
        *nnz_jac = c.jac.nnz;
        *nnz_hess = c.hess.as_ref().map_or(0, |h| h.nnz);
    }
    1
}

unsafe extern "C" fn init<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    init_x: sys::CNLP_Bool,
    x: *mut sys::CNLP_Number,
    init_z: sys::CNLP_Bool,
    z_l: *mut sys::CNLP_Number,
    z_u: *mut sys::CNLP_Number,
    m: sys::CNLP_Index,
    init_lambda: sys::CNLP_Bool,
    lambda: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    if n != c.n_c || m != c.m_c {
        return 0;
    }
    let (nn, mm) = (c.n, c.m);
    // SAFETY: Ipopt passes arrays of length n (x, z) and m (lambda) when the flags are set.
    unsafe {
        if init_x != 0 {
            slice_mut(x, nn).copy_from_slice(&c.x0);
        }
        let warm = c.warm;
        if init_z != 0 {
            let zl = slice_mut(z_l, nn);
            let zu = slice_mut(z_u, nn);
            match warm.and_then(|w| {
                Some((
                    w.lower_bound_multipliers.as_ref()?,
                    w.upper_bound_multipliers.as_ref()?,
                ))
            }) {
                Some((l, u)) if l.len() == nn && u.len() == nn => {
                    zl.copy_from_slice(l);
                    zu.copy_from_slice(u);
                }
                _ => {
                    zl.fill(1.0);
                    zu.fill(1.0);
                }
            }
        }
        if init_lambda != 0 {
            let lam = slice_mut(lambda, mm);
            match warm.and_then(|w| w.constraint_multipliers.as_ref()) {
                Some(l) if l.len() == mm => lam.copy_from_slice(l),
                _ => lam.fill(0.0),
            }
        }
    }
    1
}

unsafe extern "C" fn bounds<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    x_l: *mut sys::CNLP_Number,
    x_u: *mut sys::CNLP_Number,
    m: sys::CNLP_Index,
    g_l: *mut sys::CNLP_Number,
    g_u: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    if n != c.n_c || m != c.m_c {
        return 0;
    }
    let clip = |v: f64| v.clamp(-IPOPT_INF, IPOPT_INF);
    // SAFETY: Ipopt passes arrays of length n and m.
    unsafe {
        let out = [
            (x_l, &c.bounds.x_lower),
            (x_u, &c.bounds.x_upper),
            (g_l, &c.bounds.g_lower),
            (g_u, &c.bounds.g_upper),
        ];
        for (ptr, src) in out {
            let dst = slice_mut(ptr, src.len());
            for (d, &s) in dst.iter_mut().zip(src.iter()) {
                *d = clip(s);
            }
        }
    }
    1
}

unsafe extern "C" fn eval_f<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    obj: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    c.guard("objective", |c| {
        let n = length("objective", c.n, n)?;
        // SAFETY: x has n entries; obj is a valid out-pointer.
        let x = unsafe { slice(x, n) };
        c.counts.objective += 1;
        let f = c.nlp.objective(x).map_err(eval_err)?;
        finite("objective", &[f])?;
        unsafe { *obj = f };
        Ok(())
    })
}

unsafe extern "C" fn eval_grad_f<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    grad: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    c.guard("gradient", |c| {
        let n = length("gradient", c.n, n)?;
        // SAFETY: x and grad have n entries.
        let (x, grad) = unsafe { (slice(x, n), slice_mut(grad, n)) };
        c.counts.gradient += 1;
        c.nlp.gradient(x, grad).map_err(eval_err)?;
        finite("gradient", grad)
    })
}

unsafe extern "C" fn eval_g<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    m: sys::CNLP_Index,
    g: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    c.guard("constraints", |c| {
        let n = length("constraints", c.n, n)?;
        let m = length("constraints", c.m, m)?;
        // SAFETY: x has n entries, g has m entries.
        let (x, g) = unsafe { (slice(x, n), slice_mut(g, m)) };
        c.counts.constraints += 1;
        c.nlp.constraints(x, g).map_err(eval_err)?;
        finite("constraints", g)
    })
}

/// Write a converted pattern into Ipopt's structure arrays.
///
/// # Safety
/// `rows` and `cols` must point to `p.len()` writable entries.
unsafe fn write_structure(p: &IndexPattern, rows: *mut Index, cols: *mut Index) {
    // SAFETY: guaranteed by the caller.
    let (r, c) = unsafe { (slice_mut(rows, p.len()), slice_mut(cols, p.len())) };
    r.copy_from_slice(&p.rows);
    c.copy_from_slice(&p.cols);
}

unsafe extern "C" fn eval_jac_g<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    _m: sys::CNLP_Index,
    nele: sys::CNLP_Index,
    rows: *mut sys::CNLP_Index,
    cols: *mut sys::CNLP_Index,
    values: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    c.guard("jacobian", |c| {
        let nnz = length("jacobian", c.jac.len(), nele)?;
        if values.is_null() {
            // SAFETY: structure request; rows/cols have nele == nnz entries.
            unsafe { write_structure(&c.jac, rows, cols) };
            return Ok(());
        }
        let n = length("jacobian", c.n, n)?;
        // SAFETY: x has n entries, values has nnz entries.
        let (x, v) = unsafe { (slice(x, n), slice_mut(values, nnz)) };
        c.counts.jacobian += 1;
        c.nlp.jacobian_values(x, v).map_err(eval_err)?;
        finite("jacobian", v)
    })
}

unsafe extern "C" fn eval_h<P: Nlp + ?Sized>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    obj_factor: sys::CNLP_Number,
    m: sys::CNLP_Index,
    lambda: *const sys::CNLP_Number,
    _new_lambda: sys::CNLP_Bool,
    nele: sys::CNLP_Index,
    rows: *mut sys::CNLP_Index,
    cols: *mut sys::CNLP_Index,
    values: *mut sys::CNLP_Number,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    c.guard("hessian", |c| {
        let Some(hess) = c.hess.as_ref() else {
            return Err(Guarded::Fatal(Error::InvalidProblem(
                "Ipopt asked for a Hessian the problem does not provide".into(),
            )));
        };
        let nnz = length("hessian", hess.len(), nele)?;
        if values.is_null() {
            // SAFETY: structure request; rows/cols have nele == nnz entries.
            unsafe { write_structure(hess, rows, cols) };
            return Ok(());
        }
        let n = length("hessian", c.n, n)?;
        let m = length("hessian", c.m, m)?;
        // SAFETY: x has n entries, lambda m, values nnz.
        let (x, lambda, v) = unsafe { (slice(x, n), slice(lambda, m), slice_mut(values, nnz)) };
        c.counts.hessian += 1;
        c.nlp
            .hessian_values(x, obj_factor, lambda, v)
            .map_err(eval_err)?;
        finite("hessian", v)
    })
}

unsafe extern "C" fn intermediate<P: Nlp + ?Sized>(
    mode: sys::CNLP_AlgorithmMode,
    iter: sys::CNLP_Index,
    obj: sys::CNLP_Number,
    inf_pr: sys::CNLP_Number,
    inf_du: sys::CNLP_Number,
    mu: sys::CNLP_Number,
    d_norm: sys::CNLP_Number,
    _reg: sys::CNLP_Number,
    _alpha_du: sys::CNLP_Number,
    _alpha_pr: sys::CNLP_Number,
    _ls: sys::CNLP_Index,
    user_data: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: see `ctx`.
    let c = unsafe { ctx::<P>(user_data) };
    c.iterations = usize::try_from(iter).unwrap_or(0);
    if c.fatal.is_some() {
        return 0;
    }
    let info = IterInfo {
        iteration: c.iterations,
        objective: obj,
        inf_pr,
        inf_du,
        mu,
        step_norm: d_norm,
        restoration: mode == sys::CNLP_AlgorithmMode_CNLP_RESTORATION_PHASE_MODE,
    };
    let Some(cb) = c.callback.as_mut() else {
        return 1;
    };
    match catch_unwind(AssertUnwindSafe(|| cb(&info))) {
        Ok(true) => 1,
        Ok(false) => {
            c.user_stopped = true;
            0
        }
        Err(payload) => {
            c.fatal = Some(Error::CallbackPanic {
                callback: "intermediate",
                message: panic_message(payload.as_ref()),
            });
            0
        }
    }
}

/// Raw outcome of a solve, copied out of Ipopt's buffers.
pub(super) struct RawResult {
    pub status: i32,
    pub x: Vec<f64>,
    pub objective: f64,
    pub g: Vec<f64>,
    pub mult_g: Vec<f64>,
    pub mult_x_l: Vec<f64>,
    pub mult_x_u: Vec<f64>,
}

/// An option value for Ipopt.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    /// A string-valued option (e.g. `mu_strategy = adaptive`).
    Str(String),
    /// A number-valued option (e.g. `tol = 1e-8`).
    Num(f64),
    /// An integer-valued option (e.g. `max_iter = 3000`).
    Int(i32),
}

/// Owned Ipopt problem handle; freed on drop.
pub(super) struct Handle {
    ptr: sys::CNLP_ProblemPtr,
}

impl Handle {
    /// Create a problem whose callbacks expect a `Context<P>` as user data.
    pub(super) fn new<P: Nlp + ?Sized>() -> Result<Handle, Error> {
        let mut ptr: sys::CNLP_ProblemPtr = std::ptr::null_mut();
        // SAFETY: all callbacks are valid `extern "C"` functions with the cnlp signatures;
        // `ptr` is a valid out-pointer. Index style 0 = C (zero-based).
        let status = unsafe {
            sys::cnlp_create_problem(
                &mut ptr,
                0,
                Some(sizes::<P>),
                Some(init::<P>),
                Some(bounds::<P>),
                Some(eval_f::<P>),
                Some(eval_g::<P>),
                Some(eval_grad_f::<P>),
                Some(eval_jac_g::<P>),
                Some(eval_h::<P>),
                None,
            )
        };
        if status != sys::CNLP_CreateProblemStatus_CNLP_SUCCESS || ptr.is_null() {
            return Err(Error::Ipopt(format!(
                "could not create the problem (code {status})"
            )));
        }
        let handle = Handle { ptr };
        // SAFETY: ptr is a live problem; the callback has the cnlp signature.
        unsafe { sys::cnlp_set_intermediate_callback(handle.ptr, Some(intermediate::<P>)) };
        Ok(handle)
    }

    /// Set one option; `false` if Ipopt rejected the name or value.
    pub(super) fn set_option(&mut self, name: &str, value: &OptionValue) -> Result<bool, Error> {
        let key = CString::new(name).map_err(|_| Error::InvalidOption {
            name: name.into(),
            reason: "contains a NUL byte".into(),
        })?;
        // SAFETY: ptr is live; key and value are NUL-terminated strings that outlive the call.
        let ok = unsafe {
            match value {
                OptionValue::Str(s) => {
                    let v = CString::new(s.as_str()).map_err(|_| Error::InvalidOption {
                        name: name.into(),
                        reason: "value contains a NUL byte".into(),
                    })?;
                    sys::cnlp_add_str_option(self.ptr, key.as_ptr(), v.as_ptr())
                }
                OptionValue::Num(v) => sys::cnlp_add_num_option(self.ptr, key.as_ptr(), *v),
                OptionValue::Int(v) => sys::cnlp_add_int_option(self.ptr, key.as_ptr(), *v),
            }
        };
        Ok(ok != 0)
    }

    /// Run Ipopt on `ctx`'s problem and copy the result out.
    pub(super) fn solve<P: Nlp + ?Sized>(&mut self, ctx: &mut Context<'_, P>) -> RawResult {
        let user_data = ctx as *mut Context<'_, P> as *mut c_void;
        // SAFETY: `user_data` points to `ctx`, alive and exclusively borrowed for the whole
        // call. `cnlp_init_solution` sizes the solution buffers (n, m) and fills them with
        // the starting point, so they are valid to read even if the solve stops early.
        unsafe {
            sys::cnlp_init_solution(self.ptr, user_data);
            let r = sys::cnlp_solve(self.ptr, user_data);
            let (n, m) = (ctx.n, ctx.m);
            let copy = |p: *const f64, len: usize| slice(p, len).to_vec();
            RawResult {
                status: r.status,
                x: copy(r.data.x, n),
                objective: r.obj_val,
                g: copy(r.g, m),
                mult_g: copy(r.data.mult_g, m),
                mult_x_l: copy(r.data.mult_x_L, n),
                mult_x_u: copy(r.data.mult_x_U, n),
            }
        }
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        // SAFETY: ptr was created by cnlp_create_problem and is freed exactly once.
        unsafe { sys::cnlp_free_problem(self.ptr) };
    }
}

/// Ipopt's return codes, re-exported for the status mapping.
pub(super) mod code {
    use ipopt_sys as sys;
    pub(crate) const SUCCEEDED: i32 = sys::CNLP_ApplicationReturnStatus_CNLP_SOLVE_SUCCEEDED;
    pub(crate) const ACCEPTABLE: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_SOLVED_TO_ACCEPTABLE_LEVEL;
    pub(crate) const INFEASIBLE: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_INFEASIBLE_PROBLEM_DETECTED;
    pub(crate) const STEP_TOO_SMALL: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_SEARCH_DIRECTION_BECOMES_TOO_SMALL;
    pub(crate) const DIVERGING: i32 = sys::CNLP_ApplicationReturnStatus_CNLP_DIVERGING_ITERATES;
    pub(crate) const USER_STOP: i32 = sys::CNLP_ApplicationReturnStatus_CNLP_USER_REQUESTED_STOP;
    pub(crate) const FEASIBLE_POINT: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_FEASIBLE_POINT_FOUND;
    pub(crate) const MAX_ITER: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_MAXIMUM_ITERATIONS_EXCEEDED;
    pub(crate) const RESTORATION_FAILED: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_RESTORATION_FAILED;
    pub(crate) const STEP_ERROR: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_ERROR_IN_STEP_COMPUTATION;
    pub(crate) const MAX_CPU: i32 = sys::CNLP_ApplicationReturnStatus_CNLP_MAXIMUM_CPUTIME_EXCEEDED;
    pub(crate) const TOO_FEW_DOF: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_NOT_ENOUGH_DEGREES_OF_FREEDOM;
    pub(crate) const INVALID_PROBLEM: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_INVALID_PROBLEM_DEFINITION;
    pub(crate) const INVALID_OPTION: i32 = sys::CNLP_ApplicationReturnStatus_CNLP_INVALID_OPTION;
    pub(crate) const INVALID_NUMBER: i32 =
        sys::CNLP_ApplicationReturnStatus_CNLP_INVALID_NUMBER_DETECTED;
}
