//! The exact discrete adjoint of the integrator: gradients of a terminal function with respect
//! to all controls in one backward sweep.
//!
//! Interval `k` maps `(q_k, p_k, u_k)` to `(q_{k+1}, p_{k+1})` through
//! `R = p_k + D₁L_d(q_k, q_{k+1}) + (h/2)Bu_k = 0` and `p_{k+1} = D₂L_d(q_k, q_{k+1}) + (h/2)Bu_k`.
//! For a terminal function `Φ(q_K, p_K)` with adjoints `λ_q = ∂Φ/∂q_{k+1}`, `λ_p = ∂Φ/∂p_{k+1}`
//! the sweep `k = K−1, …, 0` is
//!
//! ```text
//!   g      = λ_q + D₂₂ᵀ λ_p                  (q_{k+1} also moves p_{k+1})
//!   μ      = D₁₂⁻ᵀ g                         (the Newton matrix of step k, transposed)
//!   ∂Φ/∂u_k = (h/2) Bᵀ (λ_p − μ)
//!   λ_p   ← −μ
//!   λ_q   ← −D₁₁ᵀ μ + D₂₁ᵀ λ_p(old)
//! ```
//!
//! using the slot blocks stored by the forward pass at the converged points, so the gradient
//! is exact for the discrete system (up to the Newton tolerance). No allocation.
//!
//! The terminal function is built from a [`Task`] residual `r(q_K, q̇_K)` with
//! `q̇_K = M(q_K)⁻¹ p_K`; [`terminal_jacobian`] returns `r` and `∂r/∂(q_K, p_K)` by dual numbers.

use nalgebra::SVector;

use super::integrator::{Trajectory, VariationalIntegrator};
use crate::ad::{Dual, Real};
use crate::mechanics::{lift_params, solve_small, LagrangianSystem, Task, MAX_PARAMS, MAX_TASK};

/// Backward sweeps over a stored trajectory.
pub struct Adjoint;

impl Adjoint {
    /// Add `weight · ∂Φ/∂u` to `grad_u` (`K × m`, row per interval), given
    /// `∂Φ/∂q_K = dq` and `∂Φ/∂p_K = dp`.
    pub fn backward<S: LagrangianSystem<N>, const N: usize>(
        integ: &VariationalIntegrator<'_, S, N>,
        traj: &Trajectory<N>,
        dq: &[f64; N],
        dp: &[f64; N],
        weight: f64,
        grad_u: &mut [f64],
    ) -> Result<(), super::SimError> {
        let m = integ.m;
        let hh = 0.5 * integ.h * weight;
        let mut lq = SVector::<f64, N>::from(*dq);
        let mut lp = SVector::<f64, N>::from(*dp);
        for k in (0..traj.intervals()).rev() {
            let blk = &traj.blocks[k];
            let g = lq + blk.d22.tr_mul(&lp);
            let mu = super::solve(&blk.d12.transpose(), &g)
                .ok_or(super::SimError::Singular { step: k })?;
            let w = lp - mu;
            let row = &mut grad_u[k * m..(k + 1) * m];
            for (j, gj) in row.iter_mut().enumerate() {
                let mut s = 0.0;
                for i in 0..N {
                    s += integ.b[i * m + j] * w[i];
                }
                *gj += hh * s;
            }
            let lq_new = -blk.d11.tr_mul(&mu) + blk.d21.tr_mul(&lp);
            lp = -mu;
            lq = lq_new;
        }
        Ok(())
    }
}

/// A task residual and its Jacobian at the final node.
#[derive(Debug, Clone, Copy)]
pub struct TerminalJacobian<const N: usize> {
    pub dim: usize,
    /// `r(q_K, q̇_K)`.
    pub r: [f64; MAX_TASK],
    /// `∂rᵢ/∂q_K`.
    pub dq: [[f64; N]; MAX_TASK],
    /// `∂rᵢ/∂p_K`.
    pub dp: [[f64; N]; MAX_TASK],
}

/// The task residual `r(q, M(q)⁻¹p)` and its derivatives in `(q, p)` (`2N` dual passes).
pub fn terminal_jacobian<S, Tk, const N: usize>(
    sys: &S,
    task: &Tk,
    q: &[f64; N],
    p: &[f64; N],
    params: &[f64],
) -> TerminalJacobian<N>
where
    S: LagrangianSystem<N> + ?Sized,
    Tk: Task<N> + ?Sized,
{
    let dim = task.dim();
    assert!(dim <= MAX_TASK && params.len() <= MAX_PARAMS);
    let pp = lift_params::<Dual<f64>>(params);
    let mut out = TerminalJacobian {
        dim,
        r: [0.0; MAX_TASK],
        dq: [[0.0; N]; MAX_TASK],
        dp: [[0.0; N]; MAX_TASK],
    };
    let mut res = [Dual::<f64>::cst(0.0); MAX_TASK];
    for dir in 0..2 * N {
        let mut qd = [Dual::<f64>::cst(0.0); N];
        let mut pd = [Dual::<f64>::cst(0.0); N];
        for i in 0..N {
            qd[i] = Dual::new(q[i], if dir == i { 1.0 } else { 0.0 });
            pd[i] = Dual::new(p[i], if dir == N + i { 1.0 } else { 0.0 });
        }
        let mass = sys.mass_matrix(&qd, &pp[..params.len()]);
        let qdot = solve_small(mass, pd).expect("singular mass matrix");
        task.residual(&qd, &qdot, &pp[..params.len()], &mut res[..dim]);
        for i in 0..dim {
            out.r[i] = res[i].re;
            if dir < N {
                out.dq[i][dir] = res[i].eps;
            } else {
                out.dp[i][dir - N] = res[i].eps;
            }
        }
    }
    out
}
