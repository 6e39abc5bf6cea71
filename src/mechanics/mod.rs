//! Lagrangian mechanical systems with parameters.
//!
//! A system with `N` degrees of freedom, parameters `p` and controls `u ∈ Rᵐ` is
//!
//! ```text
//!     L(q, q̇; p) = ½ q̇ᵀ M(q; p) q̇ − V(q; p),       generalized forces  f = B u
//! ```
//!
//! with a symmetric positive definite mass matrix `M` and an input map `B(p)` (`N × m`,
//! constant in `q`). A user writes `M` and `V` once, generically over [`Real`]; everything the
//! integrator, the transcription and the adjoint need (first and second derivatives of `M` and
//! `V` in `q`) is derived by forward-mode automatic differentiation in
//! [`LagrangianSystem::derivatives`]. A system may override that method with hand-coded
//! derivatives for speed (the robot arm does), or override
//! [`LagrangianSystem::lagrangian_derivatives`] directly (the symbolic systems of problem
//! files do, with compiled symbolic derivatives: [`symbolic`]). Higher derivatives (for exact
//! Hessians of the transcription) come from evaluating [`LagrangianSystem::lagrangian_gradient`]
//! with nested dual numbers: by default the generic `M` and `V` (the URDF systems override it
//! with a recursion: [`urdf`]).
//!
//! A [`Task`] is the terminal requirement `r(q(t_f), q̇(t_f); p) = 0` (for the robot arm: tip at
//! the goal, at rest); it is also the residual of the performance measure `Y = |r|²`.

pub mod cart_pole;
pub mod frame_path;
pub mod robot_arm;
pub mod symbolic;
pub mod urdf;

use crate::ad::{Dual, Dual2, Real};
use crate::lanes::{SinCos, L4, LANES};

/// A system that cannot be built from its description (a URDF robot with its options, a
/// system of expressions): the message names the problem-file key (`system.frame`,
/// `system.potential`, …) or the URDF element, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct SystemError {
    /// What is wrong, naming the key or element.
    pub message: String,
}

impl From<String> for SystemError {
    fn from(message: String) -> Self {
        SystemError { message }
    }
}

/// A Lagrangian system `L = ½ q̇ᵀM(q;p)q̇ − V(q;p)` with `N` degrees of freedom.
///
/// Parameters `p` are plain numbers: everything is differentiated in `q` (and `q̇`), never
/// in `p`, so generic code multiplies `T` by `f64` parameters.
pub trait LagrangianSystem<const N: usize>: Sync {
    /// Number of controls `m`.
    fn num_controls(&self) -> usize;

    /// Names of the parameters, in order.
    fn param_names(&self) -> Vec<String>;

    /// The mass matrix `M(q; p)` (symmetric).
    fn mass_matrix<T: Real>(&self, q: &[T; N], p: &[f64]) -> [[T; N]; N];

    /// The potential `V(q; p)`.
    fn potential<T: Real>(&self, q: &[T; N], p: &[f64]) -> T;

    /// The input map `B(p)` into `b` as `N` rows of `m` entries (row-major, length `N·m`).
    fn input_matrix(&self, p: &[f64], b: &mut [f64]);

    /// `M`, `∂M`, `∂²M`, `∇V`, `∇²V` at `q` (default: automatic differentiation).
    fn derivatives(&self, q: &[f64; N], p: &[f64]) -> MechDerivs<N> {
        derivatives_by_ad(self, q, p)
    }

    /// `L_q`, `L_v`, `L_qq`, `L_qv` and `M` at `(c, v)`: what one integrator step needs
    /// (default: contracted from [`Self::derivatives`]; a system with a cheaper route, such as
    /// compiled symbolic derivatives, overrides it).
    fn lagrangian_derivatives(&self, c: &[f64; N], v: &[f64; N], p: &[f64]) -> LagDerivs<N> {
        LagDerivs::from_mech(&self.derivatives(c, p), v)
    }

    /// `(L_q, L_v)` at `(c, v)` over any scalar type: the slots of the discrete Lagrangian
    /// over nested duals (exact transcription Hessians) are built from it (default:
    /// [`lagrangian_dq`] and [`mass_times`]; a system with a cheaper exact route, such as a
    /// recursive one, overrides it).
    fn lagrangian_gradient<T: Real>(&self, c: &[T; N], v: &[T; N], p: &[f64]) -> ([T; N], [T; N]) {
        (lagrangian_dq(self, c, v, p), mass_times(self, c, v, p))
    }

    /// The system's vectorized kernel, if it has one: the sampled objectives then sweep their
    /// samples in lanes of [`LANES`] (`vi/lanes.rs`); otherwise one by one (default).
    /// A system with a kernel returns `Some(self)`.
    fn lanes(&self) -> Option<&dyn LaneKernel<N>> {
        None
    }
}

/// A vectorized kernel of a [`LagrangianSystem`] (opt-in, through
/// [`LagrangianSystem::lanes`]): [`LagrangianSystem::lagrangian_derivatives`] at [`LANES`]
/// points at once.
pub trait LaneKernel<const N: usize>: Sync {
    /// `L_q`, `L_v`, `L_qq`, `L_qv` and `M` at the lanes' `(c, v)` into `out` (every entry
    /// written), lane `l` with parameters `p[l]`. `trig` is the kernel's own scratch across
    /// the calls of one integrator step (reset at the step's predictor): a kernel that takes
    /// `sin`/`cos` of the coordinates `cᵢ` may take them by [`crate::lanes::sin_cos_near`]
    /// from `trig[i]` (the previous call's, a Newton correction away), or ignore it.
    fn lagrangian_derivatives_lanes(
        &self,
        c: &[L4; N],
        v: &[L4; N],
        p: [&[f64]; LANES],
        trig: &mut [SinCos; N],
        out: &mut LagDerivLanes<N>,
    );
}

/// [`LagDerivs`] of [`LANES`] points, structure of arrays (`lq[i][l]` is `(L_q)ᵢ` of lane
/// `l`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagDerivLanes<const N: usize> {
    /// `∂L/∂qᵢ` per lane.
    pub lq: [L4; N],
    /// `∂L/∂vᵢ = (M v)ᵢ` per lane.
    pub lv: [L4; N],
    /// `∂²L/∂qᵢ∂qₗ` per lane.
    pub lqq: [[L4; N]; N],
    /// `(L_qv)ᵢⱼ = ∂²L/∂qᵢ∂vⱼ` per lane.
    pub lqv: [[L4; N]; N],
    /// The mass matrix `M = L_vv` per lane.
    pub m: [[L4; N]; N],
}

impl<const N: usize> LagDerivLanes<N> {
    /// All entries zero in every lane.
    pub fn zero() -> Self {
        LagDerivLanes {
            lq: [[0.0; LANES]; N],
            lv: [[0.0; LANES]; N],
            lqq: [[[0.0; LANES]; N]; N],
            lqv: [[[0.0; LANES]; N]; N],
            m: [[[0.0; LANES]; N]; N],
        }
    }

    /// Write lane `l`.
    pub fn set_lane(&mut self, l: usize, d: &LagDerivs<N>) {
        for i in 0..N {
            self.lq[i][l] = d.lq[i];
            self.lv[i][l] = d.lv[i];
            for j in 0..N {
                self.lqq[i][j][l] = d.lqq[i][j];
                self.lqv[i][j][l] = d.lqv[i][j];
                self.m[i][j][l] = d.m[i][j];
            }
        }
    }
}

/// Derivatives of `M` and `V` at one configuration.
///
/// `dm[k][i][j] = ∂M_ij/∂q_k`, `d2m[k][l][i][j] = ∂²M_ij/∂q_k∂q_l`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechDerivs<const N: usize> {
    /// The mass matrix `M_ij`.
    pub m: [[f64; N]; N],
    /// First derivatives `dm[k][i][j] = ∂M_ij/∂q_k`.
    pub dm: [[[f64; N]; N]; N],
    /// Second derivatives `d2m[k][l][i][j] = ∂²M_ij/∂q_k∂q_l`.
    pub d2m: [[[[f64; N]; N]; N]; N],
    /// The gradient of the potential `∂V/∂q_k` (the generalized gravity force, negated).
    pub dv: [f64; N],
    /// The Hessian of the potential `∂²V/∂q_k∂q_l`.
    pub d2v: [[f64; N]; N],
}

impl<const N: usize> MechDerivs<N> {
    /// All derivatives zero.
    pub fn zero() -> Self {
        MechDerivs {
            m: [[0.0; N]; N],
            dm: [[[0.0; N]; N]; N],
            d2m: [[[[0.0; N]; N]; N]; N],
            dv: [0.0; N],
            d2v: [[0.0; N]; N],
        }
    }
}

/// First and second derivatives of `L(q, v) = ½vᵀM(q)v − V(q)` at one point `(c, v)`:
///
/// ```text
///   (L_q)_i = ½ vᵀ ∂ᵢM v − ∂ᵢV        L_v = M v
///   (L_qq)_il = ½ vᵀ ∂ᵢ∂ₗM v − ∂ᵢ∂ₗV   (L_qv)_ij = Σₖ ∂ᵢM_jk v_k     L_vv = M
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagDerivs<const N: usize> {
    /// `(L_q)ᵢ = ½ vᵀ ∂ᵢM v − ∂ᵢV`.
    pub lq: [f64; N],
    /// `L_v = M v` (the momentum).
    pub lv: [f64; N],
    /// `(L_qq)ᵢₗ = ½ vᵀ ∂ᵢ∂ₗM v − ∂ᵢ∂ₗV`.
    pub lqq: [[f64; N]; N],
    /// `(L_qv)ᵢⱼ = Σₖ ∂ᵢM_jk v_k = ∂(L_v)ⱼ/∂qᵢ`.
    pub lqv: [[f64; N]; N],
    /// The mass matrix `M = L_vv`.
    pub m: [[f64; N]; N],
}

impl<const N: usize> LagDerivs<N> {
    /// All derivatives zero.
    pub fn zero() -> Self {
        LagDerivs {
            lq: [0.0; N],
            lv: [0.0; N],
            lqq: [[0.0; N]; N],
            lqv: [[0.0; N]; N],
            m: [[0.0; N]; N],
        }
    }

    /// Contract the derivatives of `M` and `V` with the velocity `v`.
    pub fn from_mech(d: &MechDerivs<N>, v: &[f64; N]) -> Self {
        let mut out = LagDerivs::zero();
        out.m = d.m;
        for i in 0..N {
            let mut s = 0.0;
            for j in 0..N {
                out.lv[i] += d.m[i][j] * v[j];
                let mut t = 0.0;
                for k in 0..N {
                    s += v[j] * d.dm[i][j][k] * v[k];
                    t += d.dm[i][j][k] * v[k];
                }
                out.lqv[i][j] = t;
            }
            out.lq[i] = 0.5 * s - d.dv[i];
            for l in 0..N {
                let mut s2 = 0.0;
                for j in 0..N {
                    for k in 0..N {
                        s2 += v[j] * d.d2m[i][l][j][k] * v[k];
                    }
                }
                out.lqq[i][l] = 0.5 * s2 - d.d2v[i][l];
            }
        }
        out
    }
}

/// [`MechDerivs`] by hyper-dual numbers: one evaluation of `M` and `V` per pair `k ≥ l`.
pub fn derivatives_by_ad<S, const N: usize>(sys: &S, q: &[f64; N], p: &[f64]) -> MechDerivs<N>
where
    S: LagrangianSystem<N> + ?Sized,
{
    let mut d = MechDerivs::zero();
    for k in 0..N {
        for l in 0..=k {
            let mut qd = [Dual2::cst(0.0); N];
            for i in 0..N {
                qd[i] = Dual2::seed(q[i], (i == k) as u8 as f64, (i == l) as u8 as f64);
            }
            let m = sys.mass_matrix(&qd, p);
            let v = sys.potential(&qd, p);
            for i in 0..N {
                for j in 0..N {
                    let (val, dk, dl, dkl) = m[i][j].parts();
                    d.m[i][j] = val;
                    d.dm[k][i][j] = dk;
                    d.dm[l][i][j] = dl;
                    d.d2m[k][l][i][j] = dkl;
                    d.d2m[l][k][i][j] = dkl;
                }
            }
            let (_, dk, dl, dkl) = v.parts();
            d.dv[k] = dk;
            d.dv[l] = dl;
            d.d2v[k][l] = dkl;
            d.d2v[l][k] = dkl;
        }
    }
    d
}

/// `∂L/∂q` at `(c, v)` for any scalar type, by one more dual layer per coordinate:
/// `(∂L/∂q)_i = ½ vᵀ ∂ᵢM(c) v − ∂ᵢV(c)`.
pub fn lagrangian_dq<S, T, const N: usize>(sys: &S, c: &[T; N], v: &[T; N], p: &[f64]) -> [T; N]
where
    S: LagrangianSystem<N> + ?Sized,
    T: Real,
{
    let mut out = [T::zero(); N];
    for (i, o) in out.iter_mut().enumerate() {
        let mut cd = [Dual::<T>::cst(0.0); N];
        for j in 0..N {
            cd[j] = Dual::new(c[j], if i == j { T::one() } else { T::zero() });
        }
        let m = sys.mass_matrix(&cd, p);
        let mut kin = T::zero();
        for a in 0..N {
            for b in 0..N {
                kin += v[a] * m[a][b].eps * v[b];
            }
        }
        *o = kin * 0.5 - sys.potential(&cd, p).eps;
    }
    out
}

/// `M(q) y` for any scalar type.
pub fn mass_times<S, T, const N: usize>(sys: &S, q: &[T; N], y: &[T; N], p: &[f64]) -> [T; N]
where
    S: LagrangianSystem<N> + ?Sized,
    T: Real,
{
    let m = sys.mass_matrix(q, p);
    let mut out = [T::zero(); N];
    for i in 0..N {
        for j in 0..N {
            out[i] += m[i][j] * y[j];
        }
    }
    out
}

/// Whether a symmetric matrix is positive definite (Cholesky); `Err(k)` names the first
/// leading minor (1-based) that is not positive.
pub fn cholesky_check<const N: usize>(a: &[[f64; N]; N]) -> Result<(), usize> {
    let mut l = [[0.0; N]; N];
    for j in 0..N {
        let mut d = a[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0) {
            return Err(j + 1);
        }
        l[j][j] = d.sqrt();
        for i in j + 1..N {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / l[j][j];
        }
    }
    Ok(())
}

/// Solve `A x = b` for a small dense matrix over any scalar type (Gaussian elimination with
/// partial pivoting on the values). `None` if singular.
pub fn solve_small<T: Real, const N: usize>(mut a: [[T; N]; N], mut b: [T; N]) -> Option<[T; N]> {
    for col in 0..N {
        let piv = (col..N).max_by(|&i, &j| {
            a[i][col]
                .value()
                .abs()
                .partial_cmp(&a[j][col].value().abs())
                .unwrap_or(std::cmp::Ordering::Equal)
        })?;
        if a[piv][col].value() == 0.0 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..N {
            let f = a[r][col] / a[col][col];
            for c in col..N {
                let t = a[col][c];
                a[r][c] -= f * t;
            }
            let t = b[col];
            b[r] -= f * t;
        }
    }
    let mut x = [T::zero(); N];
    for r in (0..N).rev() {
        let mut s = b[r];
        for c in r + 1..N {
            s -= a[r][c] * x[c];
        }
        x[r] = s / a[r][r];
    }
    Some(x)
}

/// The terminal requirement `r(q, q̇; p) = 0` (dimension [`Task::dim`]).
pub trait Task<const N: usize>: Sync {
    /// Number of residual components.
    fn dim(&self) -> usize;
    /// Names of the components (for reports).
    fn component_names(&self) -> Vec<String>;
    /// Write `r(q, q̇; p)` into `out` (length `dim`).
    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], p: &[f64], out: &mut [T]);
    /// The final configuration and velocity the task asks for, when it is one (for figures;
    /// default: none).
    fn goal(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        None
    }
}

/// A task with its residual weighted for the miss: `r̃ᵢ = √wᵢ rᵢ`, so that
/// `|r̃|² = Σ wᵢ rᵢ²` (`[ocp] terminal_weights`). With every `wᵢ = 1` it is the task itself to
/// the bit (`x · 1 = x`). The sampled objectives use it; the DMOC problem keeps `r = 0`.
#[derive(Debug, Clone, Copy)]
pub struct Weighted<'t, Tk> {
    /// The task.
    pub task: &'t Tk,
    /// `√wᵢ`, one per component.
    pub sqrt_weights: &'t [f64],
}

impl<Tk: Task<N>, const N: usize> Task<N> for Weighted<'_, Tk> {
    fn dim(&self) -> usize {
        self.task.dim()
    }
    fn component_names(&self) -> Vec<String> {
        self.task.component_names()
    }
    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], p: &[f64], out: &mut [T]) {
        self.task.residual(q, qdot, p, out);
        for (r, w) in out.iter_mut().zip(self.sqrt_weights) {
            *r = *r * *w;
        }
    }
    fn goal(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.task.goal()
    }
}

/// Task: reach the configuration `q` with velocity `qdot`; `r = (q − q_f, q̇ − q̇_f)`,
/// `2N` components (for the cart-pole: cart position and pole angle, then their rates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigurationTask<const N: usize> {
    /// The final configuration `q_f` (rad or m per coordinate).
    pub q: [f64; N],
    /// The final velocity `q̇_f` (rad/s or m/s per coordinate; zeros for at rest).
    pub qdot: [f64; N],
}

impl<const N: usize> Task<N> for ConfigurationTask<N> {
    fn dim(&self) -> usize {
        2 * N
    }
    fn component_names(&self) -> Vec<String> {
        (0..N)
            .map(|i| format!("q{i}"))
            .chain((0..N).map(|i| format!("qdot{i}")))
            .collect()
    }
    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], _p: &[f64], out: &mut [T]) {
        for i in 0..N {
            out[i] = q[i] - self.q[i];
            out[N + i] = qdot[i] - self.qdot[i];
        }
    }
    fn goal(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        Some((self.q.to_vec(), self.qdot.to_vec()))
    }
}

/// One of two systems or one of two tasks, chosen at run time. The whole pipeline (DMOC
/// transcription, integrator, adjoints, sampled objectives) is compiled once per system type,
/// task type and dimension `N`; the problem-file models are `Either` of the symbolic and the
/// URDF system with `Either` of their task kinds, so that they share one compiled pipeline per
/// dimension (a quarter of the monomorphized code of one pipeline per kind) at the cost of a
/// branch per call into the system or the task.
#[derive(Debug, Clone)]
pub(crate) enum Either<A, B> {
    /// The first kind.
    First(A),
    /// The second kind.
    Second(B),
}

/// `body` with `x` bound to whichever system or task an [`Either`] holds.
macro_rules! either {
    ($e:expr, $x:ident => $body:expr) => {
        match $e {
            Either::First($x) => $body,
            Either::Second($x) => $body,
        }
    };
}

impl<const N: usize, A: LagrangianSystem<N>, B: LagrangianSystem<N>> LagrangianSystem<N>
    for Either<A, B>
{
    fn num_controls(&self) -> usize {
        either!(self, s => s.num_controls())
    }
    fn param_names(&self) -> Vec<String> {
        either!(self, s => s.param_names())
    }
    fn mass_matrix<T: Real>(&self, q: &[T; N], p: &[f64]) -> [[T; N]; N] {
        either!(self, s => s.mass_matrix(q, p))
    }
    fn potential<T: Real>(&self, q: &[T; N], p: &[f64]) -> T {
        either!(self, s => s.potential(q, p))
    }
    fn input_matrix(&self, p: &[f64], b: &mut [f64]) {
        either!(self, s => s.input_matrix(p, b))
    }
    fn derivatives(&self, q: &[f64; N], p: &[f64]) -> MechDerivs<N> {
        either!(self, s => s.derivatives(q, p))
    }
    fn lagrangian_derivatives(&self, c: &[f64; N], v: &[f64; N], p: &[f64]) -> LagDerivs<N> {
        either!(self, s => s.lagrangian_derivatives(c, v, p))
    }
    fn lagrangian_gradient<T: Real>(&self, c: &[T; N], v: &[T; N], p: &[f64]) -> ([T; N], [T; N]) {
        either!(self, s => s.lagrangian_gradient(c, v, p))
    }
    fn lanes(&self) -> Option<&dyn LaneKernel<N>> {
        either!(self, s => s.lanes())
    }
}

impl<const N: usize, A: Task<N>, B: Task<N>> Task<N> for Either<A, B> {
    fn dim(&self) -> usize {
        either!(self, t => t.dim())
    }
    fn component_names(&self) -> Vec<String> {
        either!(self, t => t.component_names())
    }
    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], p: &[f64], out: &mut [T]) {
        either!(self, t => t.residual(q, qdot, p, out))
    }
    fn goal(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        either!(self, t => t.goal())
    }
}

/// A task with its residual components renamed (for tables and figures), otherwise `task`.
#[derive(Debug, Clone)]
pub struct Named<Tk> {
    /// The task.
    pub task: Tk,
    /// One name per residual component.
    pub names: Vec<String>,
}

impl<const N: usize, Tk: Task<N>> Task<N> for Named<Tk> {
    fn dim(&self) -> usize {
        self.task.dim()
    }
    fn component_names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], p: &[f64], out: &mut [T]) {
        self.task.residual(q, qdot, p, out)
    }
    fn goal(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.task.goal()
    }
}
