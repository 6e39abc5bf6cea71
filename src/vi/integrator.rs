//! Forward simulation with the variational integrator (position–momentum form, see
//! [`super`]); each step's implicit equation `R(b) = p_k + D₁L_d(q_k, b) + f_k⁻ = 0` is solved
//! for `b = q_{k+1}` by Newton's method, `b ← b − δ`, `D₁₂L_d(q_k, b) δ = R(b)`.
//!
//! # Which root, and when it has converged
//!
//! `R` has more roots than the physical one: for small `h`, `D₁₂L_d ≈ −M/h` and the root
//! near `q_k + h M⁻¹p_k` is the continuation of the motion, while other roots sit at steps
//! of order one (where the `(h/2)·½vᵀ∂M v` terms balance `M v`). Newton is kept on the
//! branch of its predictor by the restricted monotonicity test of affine-invariant Newton
//! methods (Deuflhard): a step `b − λδ` is accepted only if the next Newton correction has
//! shrunk, `|δ_next| ≤ (1 − (1 − Θ̄)λ)|δ|` with `Θ̄` = [`NewtonSettings::max_contraction`]
//! (¾ by default, i.e. `1 − λ/4`); otherwise `λ` is halved. Corrections at the rounding level
//! (below `64 ε` of the configuration) carry no information and pass. Iterates that keep
//! their corrections shrinking stay in the region around the predictor where the root is
//! unique (Kantorovich); if no `λ ≥ 1/64` passes, there is no solution near the predictor
//! (a wrong branch ahead, or a fold of the discrete flow) and the step fails with
//! [`SimError::NoContinuation`] instead of returning a far-away root.
//!
//! A step has converged when either
//! - the residual is below `tol · max(1, |p_k|∞)` or below its rounding floor
//!   `16 ε (|p_k| + |L_v| + (h/2)|L_q| + |f_k|)` (the terms `R` is summed from; a residual
//!   there cannot be reduced further), or
//! - the Newton correction is below `4 ε max(|b|∞, |b − q_k|∞)` (a few ulps of the
//!   configuration or of the step).
//!
//! # Predictors
//!
//! The Newton start of every step comes from a [`Guess`]: explicit Euler at the first step
//! and linear extrapolation `2q_k − q_{k−1}` after it, or that extrapolation corrected by the
//! second difference of a reference trajectory `P` the solution is expected to resemble,
//! `b₀ = 2q_k − q_{k−1} + (P_{k+1} − 2P_k + P_{k−1})` (the sampled objectives pass a
//! first-order model in the parameters around the nominal sample). The predictor depends only
//! on the arguments, never on what the workspace held before, so a simulation's result does
//! not depend on the order in which samples are simulated.
//!
//! # Regime
//!
//! The iteration matrix is `D₁₂ = −M/h + (h/4)L_qq + ½(L_qv − L_vq)`; Newton's contraction
//! near the root is governed by `η = |h M⁻¹((h/4)L_qq + ½(L_qv − L_vq))|`, of the order of
//! `(h ω)²` for the fastest frequency `ω` of the linearized system plus `h |v| |M⁻¹∂M|`.
//! For `η ≪ 1` (the robot arm: `h = 1/19 s`, `η ≈ 0.05`) Newton converges in two or three
//! iterations from the predictors above; as `η` approaches one the step size must shrink
//! (more intervals).

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use super::{half_force, ld_blocks, LdBlocks};
pub use crate::config::NewtonSettings;
use crate::mechanics::{mass_times, LagrangianSystem};

/// Why a simulation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The step's Newton iteration used its budget of [`NewtonSettings::max_iter`]
    /// iterations (every damped trial counts as one) without converging.
    #[error("Newton did not converge in step {step} after {iterations} iterations (residual {residual:.3e})")]
    NewtonFailed {
        /// The failed step `k` (0-based: the step from `q_k` to `q_{k+1}`).
        step: usize,
        /// The iteration cap that was reached ([`NewtonSettings::max_iter`]).
        iterations: usize,
        /// The last accepted residual `‖R‖∞` (momentum units).
        residual: f64,
    },
    #[error("no solution of step {step} near its predictor: the Newton corrections stopped contracting (factor {contraction:.2} after {iterations} iterations, residual {residual:.3e})")]
    /// No damping `λ ≥ 1/64` passed the monotonicity test: there is no solution near the
    /// predictor (a wrong branch ahead or a fold of the discrete flow, see the module docs).
    NoContinuation {
        /// The failed step `k` (0-based: the step from `q_k` to `q_{k+1}`).
        step: usize,
        /// Residual evaluations used in the step before giving up.
        iterations: usize,
        /// The contraction `|δ_next|/|δ|` of the last (smallest-λ) trial (∞ when its Newton
        /// matrix was singular or its residual not finite).
        contraction: f64,
        /// The last accepted residual `‖R‖∞` (momentum units).
        residual: f64,
    },
    /// The Newton matrix `D₁₂L_d(q_k, b)` could not be factorized.
    #[error("singular Newton matrix D12 L_d in step {step}")]
    Singular {
        /// The failed step `k` (0-based: the step from `q_k` to `q_{k+1}`).
        step: usize,
    },
    /// The residual or a Newton correction became NaN or infinite.
    #[error("non-finite state in step {step}")]
    NonFinite {
        /// The failed step `k` (0-based: the step from `q_k` to `q_{k+1}`).
        step: usize,
    },
    /// Not simulated: the run was stopped (its deadline passed or a stop was requested) while
    /// the evaluation was under way (`crate::objectives::Cancel`). Not a property of the
    /// sample: the evaluation is abandoned, not failed.
    #[error("not simulated: the run was stopped (deadline or stop request) during the evaluation")]
    Abandoned,
}

impl SimError {
    /// The step that failed.
    pub fn step(&self) -> usize {
        match *self {
            SimError::NewtonFailed { step, .. }
            | SimError::NoContinuation { step, .. }
            | SimError::Singular { step }
            | SimError::NonFinite { step } => step,
            SimError::Abandoned => 0,
        }
    }
}

/// Starting guess of each step's Newton iteration.
#[derive(Debug, Clone, Copy)]
pub enum Guess<'t, const N: usize> {
    /// Explicit Euler at the first step, linear extrapolation `2q_k − q_{k−1}` after it.
    Extrapolate,
    /// Follow a reference trajectory `P` (`K + 1` nodes): the trajectory's own step plus the
    /// reference's change of step, `b₀ = 2q_k − q_{k−1} + (P_{k+1} − 2P_k + P_{k−1})`
    /// (`b₀ = q_0 + P_1 − P_0` at the first step).
    Follow(&'t [[f64; N]]),
}

/// A simulated trajectory: nodes, momenta and the converged slot blocks of every interval
/// (kept for the adjoint). Allocated once and reused.
#[derive(Debug, Clone)]
pub struct Trajectory<const N: usize> {
    /// `q_0 … q_K` (`K + 1` nodes).
    pub q: Vec<[f64; N]>,
    /// Discrete momenta `p_0 … p_K`.
    pub p: Vec<[f64; N]>,
    /// Slot blocks of interval `k` at the converged `(q_k, q_{k+1})`.
    pub blocks: Vec<LdBlocks<N>>,
    /// The input map `B(p)` of the last simulation (row-major `N × m`).
    pub b: Vec<f64>,
    /// Newton statistics of the last simulation.
    pub stats: NewtonStats,
}

/// Newton statistics of one simulation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct NewtonStats {
    /// Newton iterations over all steps.
    pub iterations: usize,
    /// Most iterations in one step.
    pub max_iterations: usize,
    /// Largest final residual `‖R‖∞` of a step (momentum units).
    pub max_residual: f64,
    /// Largest rounding-floor estimate of a step's residual.
    pub max_floor: f64,
    /// Steps accepted at the rounding floor or by the step criterion rather than `tol`.
    pub floor_steps: usize,
}

impl<const N: usize> Trajectory<N> {
    /// Workspace for `intervals` steps and `m` controls.
    pub fn new(intervals: usize, m: usize) -> Self {
        let zero = LdBlocks {
            d1: SVector::zeros(),
            d2: SVector::zeros(),
            d11: SMatrix::zeros(),
            d12: SMatrix::zeros(),
            d21: SMatrix::zeros(),
            d22: SMatrix::zeros(),
        };
        Trajectory {
            q: vec![[0.0; N]; intervals + 1],
            p: vec![[0.0; N]; intervals + 1],
            blocks: vec![zero; intervals],
            b: vec![0.0; N * m],
            stats: NewtonStats::default(),
        }
    }

    /// Number of intervals.
    pub fn intervals(&self) -> usize {
        self.blocks.len()
    }

    /// Final configuration.
    pub fn q_final(&self) -> [f64; N] {
        *self.q.last().unwrap()
    }

    /// Final momentum.
    pub fn p_final(&self) -> [f64; N] {
        *self.p.last().unwrap()
    }
}

/// Smallest damping factor of a Newton step before the step is declared to have no solution
/// near its predictor.
const MIN_DAMPING: f64 = 1.0 / 64.0;

/// The rounding floor of a step's residual `R = p_k + D₁L_d + f`:
/// `16 ε (|p_k| + |L_v| + (h/2)|L_q| + |f|)`, with `D₁L_d = (h/2)L_q − L_v` and
/// `D₂L_d = (h/2)L_q + L_v` giving the two terms' magnitudes by their sum and difference.
#[inline]
fn rounding_floor<const N: usize>(blk: &LdBlocks<N>, pk: &SVector<f64, N>, f_abs: f64) -> f64 {
    let lq_half = 0.5 * (blk.d1 + blk.d2).amax();
    let lv = 0.5 * (blk.d2 - blk.d1).amax();
    16.0 * f64::EPSILON * (pk.amax() + lv + lq_half + f_abs)
}

/// How one step's Newton iteration ended.
#[derive(Debug, Clone, Copy)]
struct StepInfo {
    iterations: usize,
    residual: f64,
    floor: f64,
    at_floor: bool,
}

/// The integrator for one system: step `h`, number of controls `m`, Newton settings.
pub struct VariationalIntegrator<'s, S: LagrangianSystem<N>, const N: usize> {
    /// The system being integrated.
    pub sys: &'s S,
    /// The time step `h = t_f / K` (s).
    pub h: f64,
    /// Number of controls `m` per interval (the system's).
    pub m: usize,
    /// Newton settings of every step.
    pub newton: NewtonSettings,
}

#[inline]
fn amax<const N: usize>(x: &[f64; N]) -> f64 {
    x.iter().fold(0.0, |a: f64, v| a.max(v.abs()))
}

impl<'s, S: LagrangianSystem<N>, const N: usize> VariationalIntegrator<'s, S, N> {
    /// The integrator of `sys` with time step `h` (s); `m` is taken from the system.
    pub fn new(sys: &'s S, h: f64, newton: NewtonSettings) -> Self {
        VariationalIntegrator {
            sys,
            h,
            m: sys.num_controls(),
            newton,
        }
    }

    /// Simulate from `(q0, q̇0)` under piecewise-constant controls `u` (`K × m`, row per
    /// interval) with parameters `params`, into `traj` (sized for `K` intervals).
    pub fn simulate(
        &self,
        q0: &[f64; N],
        qdot0: &[f64; N],
        u: &[f64],
        params: &[f64],
        traj: &mut Trajectory<N>,
    ) -> Result<(), SimError> {
        self.simulate_with(q0, qdot0, u, params, traj, Guess::Extrapolate)
    }

    /// [`Self::simulate`] with a choice of Newton predictor (see the module docs). The result
    /// depends only on the arguments (not on what `traj` held before).
    pub fn simulate_with(
        &self,
        q0: &[f64; N],
        qdot0: &[f64; N],
        u: &[f64],
        params: &[f64],
        traj: &mut Trajectory<N>,
        guess: Guess<'_, N>,
    ) -> Result<(), SimError> {
        let k_int = traj.intervals();
        debug_assert_eq!(u.len(), k_int * self.m);
        self.sys.input_matrix(params, &mut traj.b);
        traj.q[0] = *q0;
        traj.p[0] = mass_times(self.sys, q0, qdot0, params);
        traj.stats = NewtonStats::default();
        let h = self.h;
        for k in 0..k_int {
            let uk = &u[k * self.m..(k + 1) * self.m];
            let f = half_force::<N>(&traj.b, uk, h);
            let qk = traj.q[k];
            let pk = SVector::<f64, N>::from(traj.p[k]);
            let mut b = [0.0; N];
            match guess {
                Guess::Follow(path) if k == 0 => {
                    for i in 0..N {
                        b[i] = qk[i] + (path[1][i] - path[0][i]);
                    }
                }
                Guess::Follow(path) => {
                    // own velocity, the reference's change of it
                    let qm = traj.q[k - 1];
                    for i in 0..N {
                        let accel = (path[k + 1][i] - path[k][i]) - (path[k][i] - path[k - 1][i]);
                        b[i] = qk[i] + (qk[i] - qm[i]) + accel;
                    }
                }
                Guess::Extrapolate if k == 0 => {
                    let v = self.velocity(&qk, &traj.p[k], params);
                    for i in 0..N {
                        b[i] = qk[i] + h * v[i];
                    }
                }
                Guess::Extrapolate => {
                    let qm = traj.q[k - 1];
                    for i in 0..N {
                        b[i] = 2.0 * qk[i] - qm[i];
                    }
                }
            }
            let (blk, info) = self.newton_step(k, &qk, &pk, &f, &mut b, params)?;
            let st = &mut traj.stats;
            st.iterations += info.iterations;
            st.max_iterations = st.max_iterations.max(info.iterations);
            st.max_residual = st.max_residual.max(info.residual);
            st.max_floor = st.max_floor.max(info.floor);
            st.floor_steps += info.at_floor as usize;
            traj.q[k + 1] = b;
            traj.p[k + 1] = (blk.d2 + f).into();
            traj.blocks[k] = blk;
        }
        Ok(())
    }

    /// Solve `R(b) = p_k + D₁L_d(q_k, b) + f = 0` from the predictor in `b` (damped Newton
    /// with the monotonicity test of the module docs); `b` ends at the solution.
    fn newton_step(
        &self,
        k: usize,
        qk: &[f64; N],
        pk: &SVector<f64, N>,
        f: &SVector<f64, N>,
        b: &mut [f64; N],
        params: &[f64],
    ) -> Result<(LdBlocks<N>, StepInfo), SimError> {
        let eps = f64::EPSILON;
        let h = self.h;
        let tol = self.newton.tol * pk.amax().max(1.0);
        let f_abs = f.amax();
        let max_evals = self.newton.max_iter + 1;
        let mut blk = ld_blocks(self.sys, qk, b, h, params);
        let mut r = pk + blk.d1 + f;
        let mut evals = 1;
        let mut delta: Option<SVector<f64, N>> = None;
        loop {
            let residual = r.amax();
            if !residual.is_finite() {
                return Err(SimError::NonFinite { step: k });
            }
            let floor = rounding_floor(&blk, pk, f_abs);
            let info = |at_floor: bool| StepInfo {
                iterations: evals - 1,
                residual,
                floor,
                at_floor,
            };
            if residual <= tol || residual <= floor {
                return Ok((blk, info(residual > tol)));
            }
            let d = match delta.take() {
                Some(d) => d,
                None => super::solve(&blk.d12, &r).ok_or(SimError::Singular { step: k })?,
            };
            let step = d.amax();
            if !step.is_finite() {
                return Err(SimError::NonFinite { step: k });
            }
            let mut dq = [0.0; N];
            for i in 0..N {
                dq[i] = b[i] - qk[i];
            }
            let scale = amax(b).max(amax(&dq));
            if step <= 4.0 * eps * scale {
                return Ok((blk, info(true)));
            }
            if evals >= max_evals {
                return Err(SimError::NewtonFailed {
                    step: k,
                    iterations: self.newton.max_iter,
                    residual,
                });
            }
            // damped trial steps b − λδ until the next correction has shrunk
            let mut lambda = 1.0;
            loop {
                let mut trial = *b;
                for i in 0..N {
                    trial[i] -= lambda * d[i];
                }
                let blk_t = ld_blocks(self.sys, qk, &trial, h, params);
                let r_t = pk + blk_t.d1 + f;
                evals += 1;
                let res_t = r_t.amax();
                if res_t <= tol || res_t <= rounding_floor(&blk_t, pk, f_abs) {
                    // converged at the trial: the step is accepted and the loop returns at
                    // once (the next correction, which the monotonicity test would compute,
                    // is not needed)
                    *b = trial;
                    blk = blk_t;
                    r = r_t;
                    break;
                }
                let d_t = if res_t.is_finite() {
                    super::solve(&blk_t.d12, &r_t).filter(|x| x.amax().is_finite())
                } else {
                    None
                };
                let theta = d_t.map_or(f64::INFINITY, |x| x.amax() / step);
                let noise = d_t.is_some_and(|x| x.amax() <= 64.0 * eps * scale);
                let limit = 1.0 - (1.0 - self.newton.max_contraction) * lambda;
                if theta <= limit || noise {
                    *b = trial;
                    blk = blk_t;
                    r = r_t;
                    delta = d_t;
                    break;
                }
                lambda *= 0.5;
                if evals >= max_evals {
                    return Err(SimError::NewtonFailed {
                        step: k,
                        iterations: self.newton.max_iter,
                        residual,
                    });
                }
                if lambda < MIN_DAMPING {
                    return Err(SimError::NoContinuation {
                        step: k,
                        iterations: evals - 1,
                        contraction: theta,
                        residual,
                    });
                }
            }
        }
    }

    /// Velocity `q̇ = M(q)⁻¹ p` at a node (the continuous state matching a discrete momentum).
    pub fn velocity(&self, q: &[f64; N], p: &[f64; N], params: &[f64]) -> [f64; N] {
        let m0 = self.sys.mass_matrix::<f64>(q, params);
        crate::mechanics::solve_small(m0, *p).unwrap_or([0.0; N])
    }

    /// Total energy `½ q̇ᵀM q̇ + V` at a node, with `q̇ = M⁻¹p`.
    pub fn energy(&self, q: &[f64; N], p: &[f64; N], params: &[f64]) -> f64 {
        let v = self.velocity(q, p, params);
        let kin: f64 = (0..N).map(|i| 0.5 * v[i] * p[i]).sum();
        kin + self.sys.potential(q, params)
    }
}
