//! Forward simulation with the variational integrator (position–momentum form, see
//! [`super`]); each step's implicit equation is solved by Newton's method.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use super::{half_force, ld_blocks, LdBlocks};
use crate::mechanics::{mass_times, LagrangianSystem};

/// Newton settings of one integrator step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NewtonSettings {
    /// Stop when `‖p_k + D₁L_d(q_k, q_{k+1}) + f_k⁻‖∞ ≤ tol · max(1, ‖p_k‖∞)`
    /// (momentum units). Default 1e-12.
    pub tol: f64,
    /// Maximum Newton iterations per step. Default 25.
    pub max_iter: usize,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings {
            tol: 1e-12,
            max_iter: 25,
        }
    }
}

/// Why a simulation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("Newton did not converge in step {step} after {iterations} iterations (residual {residual:.3e})")]
    NewtonFailed {
        step: usize,
        iterations: usize,
        residual: f64,
    },
    #[error("singular Newton matrix D12 L_d in step {step}")]
    Singular { step: usize },
    #[error("non-finite state in step {step}")]
    NonFinite { step: usize },
}

/// Starting guess of each step's Newton iteration.
#[derive(Debug, Clone, Copy)]
pub enum Guess<'t, const N: usize> {
    /// Linear extrapolation from the last two nodes (explicit Euler at the first step).
    Extrapolate,
    /// The trajectory already stored in the workspace, shifted (see `simulate_with`).
    Previous,
    /// Secant in parameter space: the workspace holds the trajectory of the previous sample,
    /// the argument the nodes of the one before; the step increments are extrapolated linearly.
    Secant(&'t [[f64; N]]),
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
    /// Total Newton iterations of the last simulation.
    pub newton_iterations: usize,
}

impl<const N: usize> Trajectory<N> {
    /// Workspace for `intervals` steps.
    pub fn new(intervals: usize) -> Self {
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
            newton_iterations: 0,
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

/// The integrator for one system: step `h`, input map `B`, Newton settings.
pub struct VariationalIntegrator<'s, S: LagrangianSystem<N>, const N: usize> {
    pub sys: &'s S,
    pub h: f64,
    /// `B`, row-major `N × m`.
    pub b: Vec<f64>,
    pub m: usize,
    pub newton: NewtonSettings,
}

impl<'s, S: LagrangianSystem<N>, const N: usize> VariationalIntegrator<'s, S, N> {
    pub fn new(sys: &'s S, h: f64, newton: NewtonSettings) -> Self {
        VariationalIntegrator {
            sys,
            h,
            b: sys.input_matrix(),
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

    /// [`Self::simulate`] with a choice of Newton starting guess. [`Guess::Previous`] reuses the
    /// trajectory already in `traj` (a simulation for nearby parameters or controls), shifted by
    /// the current deviation: `q_{k+1} ≈ q̃_{k+1} + (q_k − q̃_k)`. Over a fine sample grid this
    /// saves Newton iterations; the result is the same to the Newton tolerance.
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
        let mut old_k = traj.q[0];
        traj.q[0] = *q0;
        traj.p[0] = mass_times(self.sys, q0, qdot0, params);
        traj.newton_iterations = 0;
        let h = self.h;
        for k in 0..k_int {
            let uk = &u[k * self.m..(k + 1) * self.m];
            let f = half_force::<N>(&self.b, uk, h);
            let qk = traj.q[k];
            let pk = SVector::<f64, N>::from(traj.p[k]);
            let old_next = traj.q[k + 1];
            let mut b = [0.0; N];
            if let Guess::Secant(before) = guess {
                // q_{k+1} ≈ q_k + 2(q̃_{k+1} − q̃_k) − (q̂_{k+1} − q̂_k)
                for i in 0..N {
                    b[i] =
                        qk[i] + 2.0 * (old_next[i] - old_k[i]) - (before[k + 1][i] - before[k][i]);
                }
            } else if matches!(guess, Guess::Previous) {
                for i in 0..N {
                    b[i] = old_next[i] + (qk[i] - old_k[i]);
                }
            } else if k == 0 {
                // explicit Euler at the first step
                let m0 = self.sys.derivatives(&qk, params).m;
                let mm = SMatrix::<f64, N, N>::from_fn(|i, j| m0[i][j]);
                let v = super::solve(&mm, &pk).unwrap_or_else(SVector::zeros);
                for i in 0..N {
                    b[i] = qk[i] + h * v[i];
                }
            } else {
                // linear extrapolation
                let qm = traj.q[k - 1];
                for i in 0..N {
                    b[i] = 2.0 * qk[i] - qm[i];
                }
            }
            old_k = old_next;
            let scale = pk.amax().max(1.0);
            let mut converged = None;
            let mut residual = f64::INFINITY;
            for it in 0..=self.newton.max_iter {
                let blk = ld_blocks(self.sys, &qk, &b, h, params);
                let r = pk + blk.d1 + f;
                residual = r.amax();
                if !residual.is_finite() {
                    return Err(SimError::NonFinite { step: k });
                }
                if residual <= self.newton.tol * scale {
                    converged = Some(blk);
                    traj.newton_iterations += it;
                    break;
                }
                if it == self.newton.max_iter {
                    break;
                }
                let delta = super::solve(&blk.d12, &r).ok_or(SimError::Singular { step: k })?;
                for i in 0..N {
                    b[i] -= delta[i];
                }
            }
            let Some(blk) = converged else {
                return Err(SimError::NewtonFailed {
                    step: k,
                    iterations: self.newton.max_iter,
                    residual,
                });
            };
            traj.q[k + 1] = b;
            let pn = blk.d2 + f;
            traj.p[k + 1] = pn.into();
            traj.blocks[k] = blk;
        }
        Ok(())
    }

    /// Velocity `q̇ = M(q)⁻¹ p` at a node (the continuous state matching a discrete momentum).
    pub fn velocity(&self, q: &[f64; N], p: &[f64; N], params: &[f64]) -> [f64; N] {
        let m0 = self.sys.derivatives(q, params).m;
        let mm = SMatrix::<f64, N, N>::from_fn(|i, j| m0[i][j]);
        let v = super::solve(&mm, &SVector::<f64, N>::from(*p)).unwrap_or_else(SVector::zeros);
        v.into()
    }

    /// Total energy `½ q̇ᵀM q̇ + V` at a node, with `q̇ = M⁻¹p`.
    pub fn energy(&self, q: &[f64; N], p: &[f64; N], params: &[f64]) -> f64 {
        let v = self.velocity(q, p, params);
        let kin: f64 = (0..N).map(|i| 0.5 * v[i] * p[i]).sum();
        kin + self.sys.potential(q, params)
    }
}
