//! DMOC: the optimal control problem transcribed with the variational integrator as
//! constraints (Ober-Blöbaum, Junge, Marsden), as a sparse [`Nlp`].
//!
//! Variables `x = (q_0, …, q_K, u_0, …, u_{K−1})` (`K` intervals, `(K+1)N + Km` entries).
//!
//! ```text
//!   minimize   J_d = Σ_k h · ½ |u_k|²
//!   subject to q_0 − q_init = 0                                           (N)
//!              p_0 + D₁L_d(q_0, q_1) + (h/2)B u_0 = 0,   p_0 = M(q_init) q̇_0  (N)
//!              D₂L_d(q_{k−1}, q_k) + D₁L_d(q_k, q_{k+1}) + (h/2)B(u_{k−1} + u_k) = 0,
//!                                                         k = 1..K−1      (N each)
//!              r(q_K, q̇_K) = 0,  q̇_K = M(q_K)⁻¹ p_K,
//!                                p_K = D₂L_d(q_{K−1}, q_K) + (h/2)B u_{K−1}   (dim r)
//!              u_min ≤ u_k ≤ u_max (optional)
//!              g_lo ≤ g(q̄_k, (q_{k+1} − q_k)/h, u_k; p) ≤ g_up,  q̄_k = (q_k + q_{k+1})/2,
//!                                               k = 0..K−1 (optional path constraints)
//! ```
//!
//! A path constraint's derivatives in `(q_k, q_{k+1}, u_k)` follow from those in
//! `x = (q̄, q̇, u)` by `x = A z`: `∂g/∂q_k = ½g_q̄ − g_q̇/h`, `∂g/∂q_{k+1} = ½g_q̄ + g_q̇/h`,
//! `∇²_z = Aᵀ∇²_x A`.
//!
//! For the robot arm (K = 19, N = 2, m = 2, r = tip position and velocity) this is the paper's
//! problem with 78 variables and 44 equality constraints.
//!
//! Derivatives are exact and sparse. The Jacobian uses the slot blocks `D₁₁, D₁₂, D₂₁, D₂₂` of
//! [`crate::vi`]; the terminal rows chain `∂r/∂(q_K, p_K)` through `p_K`. The Hessian of the
//! Lagrangian is `σ h I` on the controls plus, per interval `k`, the Hessian in `(q_k, q_{k+1})`
//! of `ψ_k = μ₁ᵀD₁L_d + μ₂ᵀD₂L_d` (`μ₁, μ₂` the multipliers of the constraints containing the
//! two slots), and for the last interval the Hessian in `(q_{K−1}, q_K, u_{K−1})` of
//! `μ₁ᵀD₁L_d + λ_rᵀ r`. Those second derivatives (third derivatives of `M` and `V`) come from
//! evaluating the generic `M` and `V` with nested dual numbers. Structures are built once.

use std::collections::BTreeMap;

use crate::ad::{Dual, Dual2, Real};
use crate::error::Error;
use crate::mechanics::{mass_times, solve_small, LagrangianSystem, Task};
use std::sync::Arc;

use crate::nlp::{EvalError, EvalResult, Nlp, Pattern};
use crate::objectives::limits::{interval_point, node_weights, PathFunction};
use crate::vi::{half_force, ld_blocks, ld_slots_generic, terminal_jacobian, LdBlocks};

/// The deterministic optimal control problem (every number of it).
#[derive(Debug, Clone, PartialEq)]
pub struct OcpSpec<const N: usize> {
    /// Initial configuration `q_init`.
    pub q0: [f64; N],
    /// Initial velocity `q̇_0`.
    pub qdot0: [f64; N],
    /// Final time `t_f` (s).
    pub t_final: f64,
    /// Number of intervals `K` (`K + 1` nodes).
    pub intervals: usize,
    /// System parameters (nominal values).
    pub params: Vec<f64>,
    /// Optional bounds on every control component: `(lower, upper)`, each of length `m`.
    pub control_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Configuration the initial guess interpolates towards (linearly from `q0`).
    pub guess_final: [f64; N],
    /// A bound `|q_{k+1,i} − q_{k,i}| ≤ Δ` on every coordinate's change in one step (rad or
    /// m), as `K·n` linear constraints; `None`: no bound. It keeps the solver away from the
    /// far roots of the discrete Euler–Lagrange equations (`docs/resolution.md`).
    pub max_step_change: Option<f64>,
    /// Position limits `lower ≤ q_k ≤ upper` at every node `k = 1 … K` (rad or m; `±∞` for an
    /// unbounded coordinate), as bounds of the node variables; `None`: no limits. `q₀` must
    /// lie within them.
    pub q_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Velocity limits `|q_{k+1,i} − q_{k,i}| / h ≤ q̇max_i` on the discrete velocity of every
    /// interval (rad/s or m/s; `∞` for none), as the `K·n` linear step rows (with
    /// [`OcpSpec::max_step_change`] the tighter of the two); `None`: no limits.
    pub qdot_max: Option<Vec<f64>>,
    /// Path constraints `lower ≤ g(q̄_k, (q_{k+1} − q_k)/h, u_k; p) ≤ upper` on every interval
    /// (`q̄_k` the midpoint), `P·K` rows with exact Jacobian and Hessian; `None`: none.
    pub path: Option<PathSpec>,
}

/// The path constraints of an OCP ([`OcpSpec::path`]); two are equal when they are the same
/// compiled functions.
#[derive(Debug, Clone)]
pub struct PathSpec(pub Arc<dyn PathFunction>);

impl PartialEq for PathSpec {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl<const N: usize> OcpSpec<N> {
    /// The DMOC variables `x` (nodes `q_0 … q_K`, then `m` controls per interval) of an
    /// initial guess: `q_k = (1 − s)q₀ + s q_f + sin(πs) b`, `s = k/K`, zero controls. With
    /// `q_f` = [`OcpSpec::guess_final`] and no bulge, the transcription's own start.
    pub fn guess_point(&self, q_final: &[f64; N], bump: Option<&[f64; N]>, x: &mut [f64]) {
        let k_int = self.intervals;
        for k in 0..=k_int {
            let s = k as f64 / k_int as f64;
            for i in 0..N {
                x[k * N + i] = (1.0 - s) * self.q0[i] + s * q_final[i];
            }
            if let Some(b) = bump {
                let bulge = (std::f64::consts::PI * s).sin();
                for i in 0..N {
                    x[k * N + i] += bulge * b[i];
                }
            }
        }
        x[(k_int + 1) * N..].fill(0.0);
    }

    /// The bound on `|q_{k+1,i} − q_{k,i}|` of coordinate `i` from
    /// [`OcpSpec::max_step_change`] and [`OcpSpec::qdot_max`] (`∞`: none).
    pub fn step_bound(&self, i: usize) -> f64 {
        let h = self.t_final / self.intervals as f64;
        let v = self.qdot_max.as_ref().map_or(f64::INFINITY, |v| h * v[i]);
        self.max_step_change.unwrap_or(f64::INFINITY).min(v)
    }

    /// Check the limits: lengths `n`, `lower ≤ upper`, no NaN, `q̇max > 0`, `q₀` within the
    /// position limits.
    pub fn check_limits(&self) -> Result<(), Error> {
        let bad = |m: String| Error::InvalidProblem(format!("OcpSpec: {m}"));
        if let Some((lo, up)) = &self.q_bounds {
            if lo.len() != N || up.len() != N {
                return Err(bad(format!(
                    "position limits need {N} entries each (one per coordinate), found {} and {}",
                    lo.len(),
                    up.len()
                )));
            }
            if let Some(i) = (0..N).find(|&i| !(lo[i] <= up[i])) {
                return Err(bad(format!(
                    "position limit {i}: lower {} is not below upper {}",
                    lo[i], up[i]
                )));
            }
            if let Some(i) = (0..N).find(|&i| !(lo[i] <= self.q0[i] && self.q0[i] <= up[i])) {
                return Err(bad(format!(
                    "q0[{i}] = {} is outside its position limits [{}, {}]",
                    self.q0[i], lo[i], up[i]
                )));
            }
        }
        if let Some((lo, up)) = &self.control_bounds {
            if let Some(i) = (0..lo.len().min(up.len())).find(|&i| !(lo[i] <= up[i])) {
                return Err(bad(format!(
                    "control limit {i}: lower {} is not below upper {}",
                    lo[i], up[i]
                )));
            }
        }
        if let Some(v) = &self.qdot_max {
            if v.len() != N {
                return Err(bad(format!(
                    "velocity limits need {N} entries (one per coordinate), found {}",
                    v.len()
                )));
            }
            if let Some(i) = (0..N).find(|&i| !(v[i] > 0.0)) {
                return Err(bad(format!(
                    "velocity limit {i} = {} must be positive",
                    v[i]
                )));
            }
        }
        Ok(())
    }

    /// Start at rest in `q0`, `intervals` steps to `t_final` (s), nominal parameters `params`
    /// (in the system's order), unbounded controls, the initial guess interpolating towards
    /// `guess_final`. [`OcpSpec::builder`] names every number instead.
    pub fn from_rest(
        q0: [f64; N],
        guess_final: [f64; N],
        t_final: f64,
        intervals: usize,
        params: Vec<f64>,
    ) -> Self {
        OcpSpec {
            q0,
            qdot0: [0.0; N],
            t_final,
            intervals,
            params,
            control_bounds: None,
            guess_final,
            max_step_change: None,
            q_bounds: None,
            qdot_max: None,
            path: None,
        }
    }

    /// A builder with named fields and parameters given by name:
    ///
    /// ```
    /// # use dmoc::mechanics::cart_pole::CartPole;
    /// let spec = dmoc::dmoc::OcpSpec::<2>::builder()
    ///     .t_final(2.0)
    ///     .intervals(40)
    ///     .q0([0.0, 0.0])
    ///     .guess_final([0.0, std::f64::consts::PI])
    ///     .param("m_cart", 1.0)
    ///     .param("m_pole", 0.1)
    ///     .param("l_pole", 0.5)
    ///     .build(&CartPole { g: 9.81 })
    ///     .unwrap();
    /// assert_eq!(spec.params, vec![1.0, 0.1, 0.5]);
    /// ```
    pub fn builder() -> OcpBuilder<N> {
        OcpBuilder::default()
    }
}

/// Builds an [`OcpSpec`] field by field (see [`OcpSpec::builder`]); [`OcpBuilder::build`]
/// checks every number and resolves the parameters by the system's names.
#[derive(Debug, Clone, Default)]
pub struct OcpBuilder<const N: usize> {
    t_final: Option<f64>,
    intervals: Option<usize>,
    q0: Option<[f64; N]>,
    qdot0: Option<[f64; N]>,
    guess_final: Option<[f64; N]>,
    control_bounds: Option<(Vec<f64>, Vec<f64>)>,
    max_step_change: Option<f64>,
    q_bounds: Option<(Vec<f64>, Vec<f64>)>,
    qdot_max: Option<Vec<f64>>,
    params: Vec<(String, f64)>,
}

impl<const N: usize> OcpBuilder<N> {
    /// Final time `t_f` (s), required.
    pub fn t_final(mut self, seconds: f64) -> Self {
        self.t_final = Some(seconds);
        self
    }
    /// Number of intervals `K`, required.
    pub fn intervals(mut self, k: usize) -> Self {
        self.intervals = Some(k);
        self
    }
    /// Initial configuration, required.
    pub fn q0(mut self, q: [f64; N]) -> Self {
        self.q0 = Some(q);
        self
    }
    /// Initial velocity (default: at rest).
    pub fn qdot0(mut self, v: [f64; N]) -> Self {
        self.qdot0 = Some(v);
        self
    }
    /// The configuration the initial guess interpolates towards (default: `q0`).
    pub fn guess_final(mut self, q: [f64; N]) -> Self {
        self.guess_final = Some(q);
        self
    }
    /// Bounds of every control component (`m` entries each; default: none).
    pub fn control_bounds(mut self, lower: Vec<f64>, upper: Vec<f64>) -> Self {
        self.control_bounds = Some((lower, upper));
        self
    }
    /// A bound on every coordinate's change in one step (rad or m), see
    /// [`OcpSpec::q_bounds`] (rad or m per coordinate); default none.
    pub fn q_bounds(mut self, lower: Vec<f64>, upper: Vec<f64>) -> Self {
        self.q_bounds = Some((lower, upper));
        self
    }

    /// [`OcpSpec::qdot_max`] (rad/s or m/s per coordinate); default none.
    pub fn qdot_max(mut self, v: Vec<f64>) -> Self {
        self.qdot_max = Some(v);
        self
    }

    /// [`OcpSpec::max_step_change`]; default none.
    pub fn max_step_change(mut self, delta: f64) -> Self {
        self.max_step_change = Some(delta);
        self
    }
    /// The nominal value of the system parameter `name` (every parameter of the system needs
    /// one).
    pub fn param(mut self, name: &str, value: f64) -> Self {
        self.params.push((name.to_string(), value));
        self
    }

    /// The spec for `sys`: every required field set, every number finite, `t_f > 0`,
    /// `K ≥ 1`, each of the system's parameters given exactly once (in any order), control
    /// bounds of `m` entries with `lower ≤ upper`.
    pub fn build<S: LagrangianSystem<N>>(self, sys: &S) -> Result<OcpSpec<N>, Error> {
        let bad = |m: String| Error::InvalidProblem(format!("OcpSpec: {m}"));
        let t_final = self
            .t_final
            .ok_or_else(|| bad("t_final is not set".into()))?;
        let intervals = self
            .intervals
            .ok_or_else(|| bad("intervals is not set".into()))?;
        let q0 = self.q0.ok_or_else(|| bad("q0 is not set".into()))?;
        if !(t_final > 0.0 && t_final.is_finite()) {
            return Err(bad(format!(
                "t_final = {t_final} must be positive and finite"
            )));
        }
        if intervals == 0 {
            return Err(bad("intervals must be at least 1".into()));
        }
        let qdot0 = self.qdot0.unwrap_or([0.0; N]);
        let guess_final = self.guess_final.unwrap_or(q0);
        for (key, v) in [
            ("q0", &q0),
            ("qdot0", &qdot0),
            ("guess_final", &guess_final),
        ] {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(bad(format!("{key} has the non-finite entry {x}")));
            }
        }
        let names = sys.param_names();
        let mut params = vec![f64::NAN; names.len()];
        for (name, value) in &self.params {
            let Some(i) = names.iter().position(|n| n == name) else {
                return Err(bad(format!(
                    "the system has no parameter `{name}` (its parameters: {})",
                    names.join(", ")
                )));
            };
            if !params[i].is_nan() {
                return Err(bad(format!("the parameter `{name}` is given twice")));
            }
            if !value.is_finite() {
                return Err(bad(format!(
                    "the parameter `{name}` = {value} is not finite"
                )));
            }
            params[i] = *value;
        }
        let missing: Vec<&str> = names
            .iter()
            .zip(&params)
            .filter(|(_, v)| v.is_nan())
            .map(|(n, _)| n.as_str())
            .collect();
        if !missing.is_empty() {
            return Err(bad(format!(
                "no value for the parameters {}",
                missing.join(", ")
            )));
        }
        if let Some(d) = self.max_step_change {
            if !(d > 0.0 && d.is_finite()) {
                return Err(bad(format!(
                    "max_step_change = {d} must be positive and finite"
                )));
            }
        }
        if let Some((lo, up)) = &self.control_bounds {
            let m = sys.num_controls();
            if lo.len() != m || up.len() != m {
                return Err(bad(format!(
                    "control bounds need {m} entries each (one per control), found {} and {}",
                    lo.len(),
                    up.len()
                )));
            }
            if let Some(i) = (0..m).find(|&i| !(lo[i] <= up[i]) || lo[i].is_nan()) {
                return Err(bad(format!(
                    "control bound {i}: lower {} is not below upper {}",
                    lo[i], up[i]
                )));
            }
        }
        let spec = OcpSpec {
            q0,
            qdot0,
            t_final,
            intervals,
            params,
            control_bounds: self.control_bounds,
            guess_final,
            max_step_change: self.max_step_change,
            q_bounds: self.q_bounds,
            qdot_max: self.qdot_max,
            path: None,
        };
        spec.check_limits()?;
        Ok(spec)
    }
}

/// The DMOC NLP for a system `S` and a task `Tk`.
pub struct DmocProblem<'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> {
    sys: &'a S,
    task: &'a Tk,
    spec: OcpSpec<N>,
    h: f64,
    b: Vec<f64>,
    m: usize,
    p0: [f64; N],
    jac: Pattern,
    hess: Pattern,
    /// Hessian entry index of each local pair `(i ≥ j)` of interval blocks `0..K−1`.
    interval_index: Vec<Vec<usize>>,
    /// Same for the last interval's `(q_{K−1}, q_K, u_{K−1})` block.
    last_index: Vec<usize>,
    /// Hessian entry index of the diagonal of every control.
    control_diag: Vec<usize>,
    /// Hessian entry indices of each interval's path block `(q_k, q_{k+1}, u_k)`.
    path_index: Vec<Vec<usize>>,
    blocks: Vec<LdBlocks<N>>,
    /// The first iterate at which the constraints, their Jacobian or the Hessian of the
    /// Lagrangian had a non-finite entry (for the diagnosis of a failed solve).
    nonfinite_at: Option<Vec<f64>>,
}

impl<'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> DmocProblem<'a, S, Tk, N> {
    /// Build the transcription (patterns are computed here, once).
    pub fn new(sys: &'a S, task: &'a Tk, spec: OcpSpec<N>) -> Result<Self, crate::Error> {
        let k = spec.intervals;
        if k < 2 {
            return Err(crate::Error::InvalidProblem(
                "DMOC needs at least 2 intervals".into(),
            ));
        }
        if !(spec.t_final > 0.0) {
            return Err(crate::Error::InvalidProblem(
                "t_final must be positive".into(),
            ));
        }
        if spec.params.len() != sys.param_names().len() {
            return Err(crate::Error::Dimension {
                what: "system parameters".into(),
                expected: sys.param_names().len(),
                got: spec.params.len(),
            });
        }
        if task.dim() == 0 {
            return Err(crate::Error::InvalidProblem(
                "the terminal task has no residual components".into(),
            ));
        }
        let m = sys.num_controls();
        if let Some((lo, up)) = &spec.control_bounds {
            if lo.len() != m || up.len() != m {
                return Err(crate::Error::Dimension {
                    what: "control bounds".into(),
                    expected: m,
                    got: lo.len().min(up.len()),
                });
            }
        }
        let h = spec.t_final / k as f64;
        let p0 = mass_times(sys, &spec.q0, &spec.qdot0, &spec.params);
        let mut b = vec![0.0; N * m];
        sys.input_matrix(&spec.params, &mut b);
        let mut me = DmocProblem {
            sys,
            task,
            h,
            b,
            m,
            p0,
            jac: Pattern::default(),
            hess: Pattern::default(),
            interval_index: Vec::new(),
            last_index: Vec::new(),
            control_diag: Vec::new(),
            path_index: Vec::new(),
            blocks: Vec::with_capacity(k),
            nonfinite_at: None,
            spec,
        };
        me.jac = me.build_jacobian_pattern();
        me.build_hessian_pattern();
        Ok(me)
    }

    /// The first iterate at which the constraints, their Jacobian or the Hessian of the
    /// Lagrangian had a non-finite entry, if one had.
    pub fn first_nonfinite_iterate(&self) -> Option<&[f64]> {
        self.nonfinite_at.as_deref()
    }

    /// Keep `x` as the first iterate with a non-finite output, if `out` has one.
    fn note_nonfinite(&mut self, x: &[f64], out: &[f64]) {
        if self.nonfinite_at.is_none() && out.iter().any(|v| !v.is_finite()) {
            self.nonfinite_at = Some(x.to_vec());
        }
    }

    /// Step `h = t_f / K`.
    pub fn step(&self) -> f64 {
        self.h
    }

    /// The OCP this transcription was built from.
    pub fn spec(&self) -> &OcpSpec<N> {
        &self.spec
    }

    fn nq(&self) -> usize {
        (self.spec.intervals + 1) * N
    }
    fn qi(&self, k: usize) -> usize {
        k * N
    }
    fn ui(&self, k: usize) -> usize {
        self.nq() + k * self.m
    }

    /// Rows of the step-change constraints (`K·n` when [`OcpSpec::max_step_change`] or
    /// [`OcpSpec::qdot_max`] is set).
    fn step_rows(&self) -> usize {
        if self.spec.max_step_change.is_some() || self.spec.qdot_max.is_some() {
            self.spec.intervals * N
        } else {
            0
        }
    }

    /// Split `x` into nodes and controls.
    pub fn unpack(&self, x: &[f64]) -> (Vec<[f64; N]>, Vec<f64>) {
        let q = (0..=self.spec.intervals)
            .map(|k| std::array::from_fn(|i| x[k * N + i]))
            .collect();
        (q, x[self.nq()..].to_vec())
    }

    fn node(&self, x: &[f64], k: usize) -> [f64; N] {
        std::array::from_fn(|i| x[k * N + i])
    }

    fn compute_blocks(&mut self, x: &[f64]) {
        self.blocks.clear();
        for k in 0..self.spec.intervals {
            let (a, b) = (self.node(x, k), self.node(x, k + 1));
            self.blocks
                .push(ld_blocks(self.sys, &a, &b, self.h, &self.spec.params));
        }
    }

    /// Path constraints per interval.
    fn path_count(&self) -> usize {
        self.spec.path.as_ref().map_or(0, |p| p.0.count())
    }

    /// First row of the path constraints.
    fn path_row0(&self) -> usize {
        self.nq() + self.task.dim() + self.step_rows()
    }

    /// `x = (q̄, q̇, u)` of interval `k` into `out` (`2N + m`).
    fn path_point(&self, x: &[f64], k: usize, out: &mut [f64]) {
        let (a, b) = (self.node(x, k), self.node(x, k + 1));
        interval_point(&a, &b, &x[self.ui(k)..self.ui(k) + self.m], self.h, out);
    }

    fn build_jacobian_pattern(&self) -> Pattern {
        let (k_int, m) = (self.spec.intervals, self.m);
        let rows = self.path_row0() + k_int * self.path_count();
        let mut p = Pattern::empty(rows, self.nq() + k_int * m);
        let block = |p: &mut Pattern, r0: usize, c0: usize, nr: usize, nc: usize| {
            for i in 0..nr {
                for j in 0..nc {
                    p.push(r0 + i, c0 + j);
                }
            }
        };
        for i in 0..N {
            p.push(i, i);
        }
        // initial condition (rows N..2N)
        block(&mut p, N, self.qi(0), N, 2 * N);
        block(&mut p, N, self.ui(0), N, m);
        for k in 1..k_int {
            let r0 = (k + 1) * N;
            block(&mut p, r0, self.qi(k - 1), N, 3 * N);
            block(&mut p, r0, self.ui(k - 1), N, 2 * m);
        }
        let r0 = self.nq();
        let d = self.task.dim();
        block(&mut p, r0, self.qi(k_int - 1), d, 2 * N);
        block(&mut p, r0, self.ui(k_int - 1), d, m);
        // step changes q_{k+1,i} − q_{k,i} (rows nq + d + k·N + i)
        if self.step_rows() > 0 {
            for k in 0..k_int {
                for i in 0..N {
                    let r = r0 + d + k * N + i;
                    p.push(r, self.qi(k) + i);
                    p.push(r, self.qi(k + 1) + i);
                }
            }
        }
        // path constraints of interval k: (q_k, q_{k+1}, u_k)
        let pc = self.path_count();
        for k in 0..k_int {
            for c in 0..pc {
                let r = self.path_row0() + k * pc + c;
                for j in 0..2 * N {
                    p.push(r, self.qi(k) + j);
                }
                for j in 0..m {
                    p.push(r, self.ui(k) + j);
                }
            }
        }
        p
    }

    fn build_hessian_pattern(&mut self) {
        let (k_int, m) = (self.spec.intervals, self.m);
        let n = self.nq() + k_int * m;
        let mut map: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let entry = |map: &mut BTreeMap<(usize, usize), usize>, r: usize, c: usize| {
            let key = if r >= c { (r, c) } else { (c, r) };
            let len = map.len();
            *map.entry(key).or_insert(len)
        };
        let globals = |k: usize, with_u: bool| -> Vec<usize> {
            let mut g: Vec<usize> = (self.qi(k)..self.qi(k) + 2 * N).collect();
            if with_u {
                g.extend(self.ui(k)..self.ui(k) + m);
            }
            g
        };
        let mut interval_index = Vec::new();
        for k in 0..k_int - 1 {
            let g = globals(k, false);
            let mut idx = Vec::new();
            for i in 0..g.len() {
                for j in 0..=i {
                    idx.push(entry(&mut map, g[i], g[j]));
                }
            }
            interval_index.push(idx);
        }
        let g = globals(k_int - 1, true);
        let mut last = Vec::new();
        for i in 0..g.len() {
            for j in 0..=i {
                last.push(entry(&mut map, g[i], g[j]));
            }
        }
        let diag: Vec<usize> = (0..k_int * m)
            .map(|j| entry(&mut map, self.nq() + j, self.nq() + j))
            .collect();
        // the path constraints' blocks (q_k, q_{k+1}, u_k), full lower triangles
        let mut path_index = Vec::new();
        if self.path_count() > 0 {
            for k in 0..k_int {
                let g = globals(k, true);
                let mut idx = Vec::new();
                for i in 0..g.len() {
                    for j in 0..=i {
                        idx.push(entry(&mut map, g[i], g[j]));
                    }
                }
                path_index.push(idx);
            }
        }
        let mut pat = Pattern::empty(n, n);
        pat.rows = vec![0; map.len()];
        pat.cols = vec![0; map.len()];
        for (&(r, c), &i) in &map {
            pat.rows[i] = r;
            pat.cols[i] = c;
        }
        self.hess = pat;
        self.interval_index = interval_index;
        self.last_index = last;
        self.control_diag = diag;
        self.path_index = path_index;
    }

    /// The task residual and `p_K` at `x` (for reports).
    pub fn terminal(&self, x: &[f64]) -> (Vec<f64>, [f64; N]) {
        let k = self.spec.intervals;
        let (a, b) = (self.node(x, k - 1), self.node(x, k));
        let blk = ld_blocks(self.sys, &a, &b, self.h, &self.spec.params);
        let f = half_force::<N>(&self.b, &x[self.ui(k - 1)..self.ui(k - 1) + self.m], self.h);
        let pk: [f64; N] = (blk.d2 + f).into();
        let tj = terminal_jacobian(self.sys, self.task, &b, &pk, &self.spec.params);
        (tj.r, pk)
    }

    /// Add `Σ_{i≥j} w · ∂²ψ/∂zᵢ∂zⱼ` of a scalar function of the local variables `z` to the
    /// Hessian values through `index`.
    fn add_local_hessian(
        z: &[f64],
        index: &[usize],
        values: &mut [f64],
        mut psi: impl FnMut(&[Dual2]) -> Dual2,
    ) {
        let mut zd: Vec<Dual2> = z.iter().map(|&v| Dual2::seed(v, 0.0, 0.0)).collect();
        let mut t = 0;
        for i in 0..z.len() {
            for j in 0..=i {
                zd[i].eps.re = 1.0;
                zd[j].re.eps = 1.0;
                values[index[t]] += psi(&zd).eps.eps;
                zd[i].eps.re = 0.0;
                zd[j].re.eps = 0.0;
                t += 1;
            }
        }
    }
}

fn dot<T: Real, const N: usize>(w: &[f64], v: &[T; N]) -> T {
    let mut s = T::zero();
    for i in 0..N {
        s += v[i] * w[i];
    }
    s
}

impl<S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> Nlp for DmocProblem<'_, S, Tk, N> {
    fn num_variables(&self) -> usize {
        self.nq() + self.spec.intervals * self.m
    }
    fn num_constraints(&self) -> usize {
        self.path_row0() + self.spec.intervals * self.path_count()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        if let Some((lo, up)) = &self.spec.control_bounds {
            for k in 0..self.spec.intervals {
                for j in 0..self.m {
                    lower[self.ui(k) + j] = lo[j];
                    upper[self.ui(k) + j] = up[j];
                }
            }
        }
        // position limits at the nodes after q₀ (q₀ is fixed by its constraint)
        if let Some((lo, up)) = &self.spec.q_bounds {
            for k in 1..=self.spec.intervals {
                for i in 0..N {
                    lower[self.qi(k) + i] = lo[i];
                    upper[self.qi(k) + i] = up[i];
                }
            }
        }
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(0.0);
        upper.fill(0.0);
        if self.step_rows() > 0 {
            let r0 = self.nq() + self.task.dim();
            for k in 0..self.spec.intervals {
                for i in 0..N {
                    let d = self.spec.step_bound(i);
                    lower[r0 + k * N + i] = -d;
                    upper[r0 + k * N + i] = d;
                }
            }
        }
        if let Some(path) = &self.spec.path {
            let (r0, pc) = (self.path_row0(), self.path_count());
            for k in 0..self.spec.intervals {
                lower[r0 + k * pc..r0 + (k + 1) * pc].copy_from_slice(path.0.lower());
                upper[r0 + k * pc..r0 + (k + 1) * pc].copy_from_slice(path.0.upper());
            }
        }
    }
    fn initial_point(&self, x: &mut [f64]) {
        self.spec.guess_point(&self.spec.guess_final, None, x);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        Ok(0.5 * self.h * x[self.nq()..].iter().map(|u| u * u).sum::<f64>())
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        let nq = self.nq();
        grad[..nq].fill(0.0);
        for (g, u) in grad[nq..].iter_mut().zip(&x[nq..]) {
            *g = self.h * u;
        }
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        self.compute_blocks(x);
        let (k_int, m, h) = (self.spec.intervals, self.m, self.h);
        let f = |k: usize| half_force::<N>(&self.b, &x[self.ui(k)..self.ui(k) + m], h);
        for i in 0..N {
            g[i] = x[i] - self.spec.q0[i];
        }
        let ic = self.blocks[0].d1 + f(0);
        for i in 0..N {
            g[N + i] = self.p0[i] + ic[i];
        }
        for k in 1..k_int {
            let del = self.blocks[k - 1].d2 + self.blocks[k].d1 + f(k - 1) + f(k);
            for i in 0..N {
                g[(k + 1) * N + i] = del[i];
            }
        }
        let b = self.node(x, k_int);
        let pk: [f64; N] = (self.blocks[k_int - 1].d2 + f(k_int - 1)).into();
        let tj = terminal_jacobian(self.sys, self.task, &b, &pk, &self.spec.params);
        let r0 = self.nq() + tj.dim;
        g[self.nq()..r0].copy_from_slice(&tj.r);
        if self.step_rows() > 0 {
            for k in 0..k_int {
                for i in 0..N {
                    g[r0 + k * N + i] = x[self.qi(k + 1) + i] - x[self.qi(k) + i];
                }
            }
        }
        if let Some(path) = &self.spec.path {
            let (r0, pc) = (self.path_row0(), self.path_count());
            let mut z = vec![0.0; 2 * N + m];
            for k in 0..k_int {
                self.path_point(x, k, &mut z);
                let out = &mut g[r0 + k * pc..r0 + (k + 1) * pc];
                path.0.eval(&z, &self.spec.params, out, None);
            }
        }
        if g.iter().any(|v| !v.is_finite()) {
            self.note_nonfinite(x, g);
            return Err(EvalError::new("non-finite constraint value"));
        }
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        self.jac.clone()
    }
    fn jacobian_values(&mut self, x: &[f64], v: &mut [f64]) -> EvalResult {
        self.compute_blocks(x);
        let (k_int, m, h) = (self.spec.intervals, self.m, self.h);
        let hb = |i: usize, j: usize| 0.5 * h * self.b[i * m + j];
        let mut t = 0;
        let mut put = |val: f64| {
            v[t] = val;
            t += 1;
        };
        for _ in 0..N {
            put(1.0);
        }
        let b0 = &self.blocks[0];
        for i in 0..N {
            for j in 0..N {
                put(b0.d11[(i, j)]);
            }
            for j in 0..N {
                put(b0.d12[(i, j)]);
            }
        }
        for i in 0..N {
            for j in 0..m {
                put(hb(i, j));
            }
        }
        for k in 1..k_int {
            let (prev, cur) = (&self.blocks[k - 1], &self.blocks[k]);
            for i in 0..N {
                for j in 0..N {
                    put(prev.d21[(i, j)]);
                }
                for j in 0..N {
                    put(prev.d22[(i, j)] + cur.d11[(i, j)]);
                }
                for j in 0..N {
                    put(cur.d12[(i, j)]);
                }
            }
            for i in 0..N {
                for _ in 0..2 {
                    for j in 0..m {
                        put(hb(i, j));
                    }
                }
            }
        }
        // terminal rows: r(q_K, p_K(q_{K-1}, q_K, u_{K-1}))
        let last = &self.blocks[k_int - 1];
        let b = self.node(x, k_int);
        let f = half_force::<N>(&self.b, &x[self.ui(k_int - 1)..self.ui(k_int - 1) + m], h);
        let pk: [f64; N] = (last.d2 + f).into();
        let tj = terminal_jacobian(self.sys, self.task, &b, &pk, &self.spec.params);
        for r in 0..tj.dim {
            for j in 0..N {
                // ∂r/∂q_{K−1} = ∂r/∂p · D₂₁
                let mut s = 0.0;
                for l in 0..N {
                    s += tj.dp[r][l] * last.d21[(l, j)];
                }
                put(s);
            }
            for j in 0..N {
                let mut s = tj.dq[r][j];
                for l in 0..N {
                    s += tj.dp[r][l] * last.d22[(l, j)];
                }
                put(s);
            }
        }
        for r in 0..tj.dim {
            for j in 0..m {
                let mut s = 0.0;
                for l in 0..N {
                    s += tj.dp[r][l] * hb(l, j);
                }
                put(s);
            }
        }
        for _ in 0..self.step_rows() {
            put(-1.0);
            put(1.0);
        }
        if let Some(path) = &self.spec.path {
            let (pc, nx) = (self.path_count(), 2 * N + m);
            let (mut z, mut g, mut jac) = (vec![0.0; nx], vec![0.0; pc], vec![0.0; pc * nx]);
            for k in 0..k_int {
                self.path_point(x, k, &mut z);
                path.0.eval(&z, &self.spec.params, &mut g, Some(&mut jac));
                for c in 0..pc {
                    let row = &jac[c * nx..(c + 1) * nx];
                    for i in 0..N {
                        put(node_weights(row, N, i, h).0);
                    }
                    for i in 0..N {
                        put(node_weights(row, N, i, h).1);
                    }
                    for j in 0..m {
                        put(row[2 * N + j]);
                    }
                }
            }
        }
        debug_assert_eq!(t, v.len());
        self.note_nonfinite(x, v);
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        Some(self.hess.clone())
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        v: &mut [f64],
    ) -> EvalResult {
        v.fill(0.0);
        let (k_int, m, h) = (self.spec.intervals, self.m, self.h);
        for &i in &self.control_diag {
            v[i] += sigma * h;
        }
        let pp = &self.spec.params;
        let sys = self.sys;
        // rows holding D₁L_d(q_k, ·): IC for k = 0, DEL_k otherwise; D₂L_d(q_k, q_{k+1}) sits in
        // DEL_{k+1} (rows (k+2)N..).
        let mu1 = |k: usize| &lambda[(k + 1) * N..(k + 2) * N];
        for k in 0..k_int - 1 {
            let z: Vec<f64> = x[self.qi(k)..self.qi(k) + 2 * N].to_vec();
            let (w1, w2) = (mu1(k), &lambda[(k + 2) * N..(k + 3) * N]);
            Self::add_local_hessian(&z, &self.interval_index[k], v, |zd| {
                let a: [Dual2; N] = std::array::from_fn(|i| zd[i]);
                let b: [Dual2; N] = std::array::from_fn(|i| zd[N + i]);
                let (d1, d2) = ld_slots_generic(sys, &a, &b, h, pp);
                dot(w1, &d1) + dot(w2, &d2)
            });
        }
        let k = k_int - 1;
        let mut z: Vec<f64> = x[self.qi(k)..self.qi(k) + 2 * N].to_vec();
        z.extend_from_slice(&x[self.ui(k)..self.ui(k) + m]);
        let w1 = mu1(k);
        let lr = &lambda[self.nq()..self.nq() + self.task.dim()];
        let dim = self.task.dim();
        let bmat = &self.b;
        let task = self.task;
        let mut r = vec![Dual2::cst(0.0); dim];
        Self::add_local_hessian(&z, &self.last_index, v, |zd| {
            let a: [Dual2; N] = std::array::from_fn(|i| zd[i]);
            let b: [Dual2; N] = std::array::from_fn(|i| zd[N + i]);
            let (d1, d2) = ld_slots_generic(sys, &a, &b, h, pp);
            let mut pk = d2;
            for i in 0..N {
                for j in 0..m {
                    pk[i] += zd[2 * N + j] * (0.5 * h * bmat[i * m + j]);
                }
            }
            let qdot = solve_small(sys.mass_matrix(&b, pp), pk).unwrap_or([Dual::cst(f64::NAN); N]);
            task.residual(&b, &qdot, pp, &mut r);
            let mut s = dot(w1, &d1);
            for i in 0..dim {
                s += r[i] * lr[i];
            }
            s
        });
        if let Some(path) = &self.spec.path {
            // Aᵀ ∇²_x(Σ_c λ_c g_c) A over z = (q_k, q_{k+1}, u_k)
            let (pc, nx) = (self.path_count(), 2 * N + m);
            let r0 = self.path_row0();
            let (mut z, mut hx) = (vec![0.0; nx], vec![0.0; nx * nx]);
            // A: x_i = ½(a_i + b_i), x_{N+i} = (b_i − a_i)/h, x_{2N+j} = u_j
            let mut a = vec![0.0; nx * nx];
            for i in 0..N {
                (a[i * nx + i], a[i * nx + N + i]) = (0.5, 0.5);
                (a[(N + i) * nx + i], a[(N + i) * nx + N + i]) = (-1.0 / h, 1.0 / h);
            }
            for j in 0..m {
                a[(2 * N + j) * nx + 2 * N + j] = 1.0;
            }
            for k in 0..k_int {
                let w = &lambda[r0 + k * pc..r0 + (k + 1) * pc];
                if w.iter().all(|w| *w == 0.0) {
                    continue;
                }
                self.path_point(x, k, &mut z);
                path.0.weighted_hessian(&z, &self.spec.params, w, &mut hx);
                let mut t = 0;
                for r in 0..nx {
                    for c in 0..=r {
                        let mut sum = 0.0;
                        for p in 0..nx {
                            for q in 0..nx {
                                sum += a[p * nx + r] * hx[p * nx + q] * a[q * nx + c];
                            }
                        }
                        v[self.path_index[k][t]] += sum;
                        t += 1;
                    }
                }
            }
        }
        self.note_nonfinite(x, v);
        Ok(())
    }
}
