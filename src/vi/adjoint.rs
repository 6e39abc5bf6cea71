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
use crate::ad::{DualBlock, Real};
use crate::mechanics::{solve_small, LagrangianSystem, Task};

/// Backward sweeps over a stored trajectory.
pub(crate) struct Adjoint;

impl Adjoint {
    /// Add `weight · ∂Φ/∂u` to `grad_u` (`K × m`, row per interval), given
    /// `∂Φ/∂q_K = dq` and `∂Φ/∂p_K = dp`.
    pub(crate) fn backward<S: LagrangianSystem<N>, const N: usize>(
        integ: &VariationalIntegrator<'_, S, N>,
        traj: &Trajectory<N>,
        dq: &[f64; N],
        dp: &[f64; N],
        weight: f64,
        grad_u: &mut [f64],
    ) -> Result<(), super::SimError> {
        Self::sweep(integ, traj, dq, dp, None, weight, grad_u)
    }

    /// Add `weight · ∂Ψ/∂u` to `grad_u` for a function `Ψ(q_1, …, q_K)` of the nodes, given its
    /// node derivatives `nodes[k] = ∂Ψ/∂q_k` (`K + 1` entries; `q_0` is fixed, so `nodes[0]`
    /// is ignored): the sweep of [`Adjoint::backward`] with `∂Ψ/∂q_k` added to `λ_q` as it
    /// reaches node `k` (the robust limits' `∇Vⱼ`, `objectives/limits.rs`).
    pub(crate) fn backward_nodes<S: LagrangianSystem<N>, const N: usize>(
        integ: &VariationalIntegrator<'_, S, N>,
        traj: &Trajectory<N>,
        nodes: &[[f64; N]],
        weight: f64,
        grad_u: &mut [f64],
    ) -> Result<(), super::SimError> {
        debug_assert_eq!(nodes.len(), traj.intervals() + 1);
        let zero = [0.0; N];
        Self::sweep(integ, traj, &zero, &zero, Some(nodes), weight, grad_u)
    }

    fn sweep<S: LagrangianSystem<N>, const N: usize>(
        integ: &VariationalIntegrator<'_, S, N>,
        traj: &Trajectory<N>,
        dq: &[f64; N],
        dp: &[f64; N],
        nodes: Option<&[[f64; N]]>,
        weight: f64,
        grad_u: &mut [f64],
    ) -> Result<(), super::SimError> {
        let m = integ.m;
        let hh = 0.5 * integ.h * weight;
        let mut lq = SVector::<f64, N>::from(*dq);
        let mut lp = SVector::<f64, N>::from(*dp);
        for k in (0..traj.intervals()).rev() {
            if let Some(nodes) = nodes {
                lq += SVector::<f64, N>::from(nodes[k + 1]);
            }
            let blk = &traj.blocks[k];
            let g = lq + blk.d22.tr_mul(&lp);
            let mu = super::solve(&blk.d12.transpose(), &g)
                .ok_or(super::SimError::Singular { step: k })?;
            let w = lp - mu;
            let row = &mut grad_u[k * m..(k + 1) * m];
            for (j, gj) in row.iter_mut().enumerate() {
                let mut s = 0.0;
                for i in 0..N {
                    s += traj.b[i * m + j] * w[i];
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

/// The node sensitivities `S_k = ∂q_k/∂u` of a stored trajectory (forward, tangent-linear):
/// for a direction `δu` (one control entry `j` of interval `k' = j / m`),
///
/// ```text
///   δq_{k+1} = −D₁₂⁻¹ (δp_k + D₁₁ δq_k + (h/2) B δu_k),
///   δp_{k+1} = D₂₁ δq_k + D₂₂ δq_{k+1} + (h/2) B δu_k,        δq_k = δp_k = 0 for k ≤ k'
/// ```
///
/// into `out[(k·N + i)·nu + j] = ∂q_{k,i}/∂u_j` (`(K + 1)·N·nu` entries, zero where `k ≤ k'`).
pub(crate) fn node_sensitivities<S: LagrangianSystem<N>, const N: usize>(
    integ: &VariationalIntegrator<'_, S, N>,
    traj: &Trajectory<N>,
    out: &mut [f64],
) -> Result<(), super::SimError> {
    let (m, kk) = (integ.m, traj.intervals());
    let nu = kk * m;
    debug_assert_eq!(out.len(), (kk + 1) * N * nu);
    out.fill(0.0);
    let hh = 0.5 * integ.h;
    for j in 0..nu {
        let (k0, c) = (j / m, j % m);
        let mut dq = SVector::<f64, N>::zeros();
        let mut dp = SVector::<f64, N>::zeros();
        for k in k0..kk {
            let blk = &traj.blocks[k];
            let f = if k == k0 {
                SVector::<f64, N>::from_fn(|i, _| hh * traj.b[i * m + c])
            } else {
                SVector::<f64, N>::zeros()
            };
            let rhs = -(dp + blk.d11 * dq + f);
            let next = super::solve(&blk.d12, &rhs).ok_or(super::SimError::Singular { step: k })?;
            dp = blk.d21 * dq + blk.d22 * next + f;
            dq = next;
            for i in 0..N {
                out[((k + 1) * N + i) * nu + j] = dq[i];
            }
        }
    }
    Ok(())
}

/// A task residual and its Jacobian at the final node (a workspace: allocate once with
/// [`TerminalJacobian::new`], refill with [`TerminalJacobian::compute`]).
#[derive(Debug, Clone)]
pub(crate) struct TerminalJacobian<const N: usize> {
    pub dim: usize,
    /// `r(q_K, q̇_K)`.
    pub r: Vec<f64>,
    /// `∂rᵢ/∂q_K`.
    pub dq: Vec<[f64; N]>,
    /// `∂rᵢ/∂p_K`.
    pub dp: Vec<[f64; N]>,
    scratch: Vec<DualBlock<N, 2>>,
}

impl<const N: usize> TerminalJacobian<N> {
    /// Whether `r` and both Jacobians are finite.
    pub(crate) fn is_finite(&self) -> bool {
        self.r
            .iter()
            .chain(self.dq.iter().flatten())
            .chain(self.dp.iter().flatten())
            .all(|v| v.is_finite())
    }

    pub(crate) fn new(dim: usize) -> Self {
        TerminalJacobian {
            dim,
            r: vec![0.0; dim],
            dq: vec![[0.0; N]; dim],
            dp: vec![[0.0; N]; dim],
            scratch: vec![DualBlock::cst(0.0); dim],
        }
    }

    /// The task residual `r(q, M(q)⁻¹p)` and its derivatives in `(q, p)` (one pass of
    /// [`DualBlock<N, 2>`]: block 0 the `q` directions, block 1 the `p` directions).
    /// A singular mass matrix gives NaN entries (callers check finiteness).
    pub(crate) fn compute<S, Tk>(
        &mut self,
        sys: &S,
        task: &Tk,
        q: &[f64; N],
        p: &[f64; N],
        params: &[f64],
    ) where
        S: LagrangianSystem<N> + ?Sized,
        Tk: Task<N> + ?Sized,
    {
        debug_assert_eq!(task.dim(), self.dim);
        let qd: [DualBlock<N, 2>; N] = std::array::from_fn(|i| DualBlock::var(q[i], 0, i));
        let pd: [DualBlock<N, 2>; N] = std::array::from_fn(|i| DualBlock::var(p[i], 1, i));
        let mass = sys.mass_matrix(&qd, params);
        let qdot = solve_small(mass, pd).unwrap_or([DualBlock::cst(f64::NAN); N]);
        task.residual(&qd, &qdot, params, &mut self.scratch);
        for i in 0..self.dim {
            let v = self.scratch[i];
            self.r[i] = v.re;
            self.dq[i] = v.eps[0];
            self.dp[i] = v.eps[1];
        }
    }
}

/// [`TerminalJacobian::compute`] into a new workspace (for one-off uses).
pub(crate) fn terminal_jacobian<S, Tk, const N: usize>(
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
    let mut tj = TerminalJacobian::new(task.dim());
    tj.compute(sys, task, q, p, params);
    tj
}
