//! The variational integrator: midpoint discrete Lagrangian, forced discrete Euler–Lagrange
//! equations, their Newton solution, and the exact discrete adjoint.
//!
//! With step `h`, nodes `q_k ≈ q(t_k)` and controls `u_k` held constant on `[t_k, t_{k+1}]`:
//!
//! ```text
//!   L_d(a, b) = h L((a+b)/2, (b−a)/h)                       midpoint discrete Lagrangian
//!   f_k⁻ = f_k⁺ = (h/2) B u_k                                discrete forces
//!   D₂L_d(q_{k−1}, q_k) + D₁L_d(q_k, q_{k+1}) + f_{k−1}⁺ + f_k⁻ = 0,  k = 1..N−1   (DEL)
//!   p₀ + D₁L_d(q₀, q₁) + f₀⁻ = 0,  p₀ = M(q₀) q̇₀              initial condition
//!   p_N = D₂L_d(q_{N−1}, q_N) + f_{N−1}⁺                      final momentum
//! ```
//!
//! The integrator marches in position–momentum form, which is the DEL system rewritten with
//! the discrete Legendre transforms `p_k = D₂L_d(q_{k−1}, q_k) + f_{k−1}⁺`:
//! solve `p_k + D₁L_d(q_k, q_{k+1}) + f_k⁻ = 0` for `q_{k+1}` (Newton, Jacobian `D₁₂L_d`),
//! then `p_{k+1} = D₂L_d(q_k, q_{k+1}) + f_k⁺`.
//!
//! With `c = (a+b)/2`, `v = (b−a)/h`, `L_q = ∂L/∂q`, `L_v = M(c)v` and the second derivatives
//! `L_qq`, `L_qv = ∂L_q/∂v` (so `L_vq = L_qvᵀ`), the slot derivatives are
//!
//! ```text
//!   D₁L_d = (h/2) L_q − L_v,                D₂L_d = (h/2) L_q + L_v
//!   D₁₁ = (h/4) L_qq − ½L_qv − ½L_vq + M/h,  D₁₂ = (h/4) L_qq + ½L_qv − ½L_vq − M/h
//!   D₂₁ = D₁₂ᵀ,                              D₂₂ = (h/4) L_qq + ½L_qv + ½L_vq + M/h
//! ```
//!
//! where `(L_q)_i = ½vᵀ∂ᵢM v − ∂ᵢV`, `(L_qq)_il = ½vᵀ∂ᵢ∂ₗM v − ∂ᵢ∂ₗV`, `(L_qv)_ij = Σₖ ∂ᵢM_jk v_k`.

pub(crate) mod adjoint;
mod integrator;
pub(crate) mod lanes;
pub mod replay;
pub mod resolution;

pub(crate) use adjoint::{node_sensitivities, terminal_jacobian, Adjoint, TerminalJacobian};
pub use integrator::{
    Guess, NewtonSettings, NewtonStats, SimError, Trajectory, VariationalIntegrator,
};
pub use replay::Replay;
pub use resolution::Resolution;

use nalgebra::{SMatrix, SVector};

use crate::ad::Real;
use crate::mechanics::{LagDerivs, LagrangianSystem};

/// `D₁L_d`, `D₂L_d` and their four Jacobian blocks at one interval `(a, b)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LdBlocks<const N: usize> {
    /// `D₁L_d(a, b) = (h/2) L_q − L_v` (momentum units).
    pub d1: SVector<f64, N>,
    /// `D₂L_d(a, b) = (h/2) L_q + L_v` (momentum units).
    pub d2: SVector<f64, N>,
    /// `D₁₁L_d = ∂D₁L_d/∂a`.
    pub d11: SMatrix<f64, N, N>,
    /// `D₁₂L_d = ∂D₁L_d/∂b`, the Newton matrix of a step.
    pub d12: SMatrix<f64, N, N>,
    /// `D₂₁L_d = ∂D₂L_d/∂a = D₁₂ᵀ`.
    pub d21: SMatrix<f64, N, N>,
    /// `D₂₂L_d = ∂D₂L_d/∂b`.
    pub d22: SMatrix<f64, N, N>,
}

/// Evaluate [`LdBlocks`] from the derivatives of `L` at the midpoint
/// ([`LagrangianSystem::lagrangian_derivatives`]).
#[inline]
pub fn ld_blocks<S, const N: usize>(
    sys: &S,
    a: &[f64; N],
    b: &[f64; N],
    h: f64,
    p: &[f64],
) -> LdBlocks<N>
where
    S: LagrangianSystem<N> + ?Sized,
{
    let mut c = [0.0; N];
    let mut v = [0.0; N];
    for i in 0..N {
        c[i] = 0.5 * (a[i] + b[i]);
        v[i] = (b[i] - a[i]) / h;
    }
    let d: LagDerivs<N> = sys.lagrangian_derivatives(&c, &v, p);
    let lq = SVector::<f64, N>::from(d.lq);
    let lv = SVector::<f64, N>::from(d.lv);
    let lqq = SMatrix::<f64, N, N>::from_fn(|i, j| d.lqq[i][j]);
    let lqv = SMatrix::<f64, N, N>::from_fn(|i, j| d.lqv[i][j]);
    let mm = SMatrix::<f64, N, N>::from_fn(|i, j| d.m[i][j]);
    let lvq = lqv.transpose();
    let q4 = lqq * (h / 4.0);
    let mh = mm / h;
    let d12 = q4 + (lqv - lvq) * 0.5 - mh;
    LdBlocks {
        d1: lq * (h / 2.0) - lv,
        d2: lq * (h / 2.0) + lv,
        d11: q4 - (lqv + lvq) * 0.5 + mh,
        d12,
        d21: d12.transpose(),
        d22: q4 + (lqv + lvq) * 0.5 + mh,
    }
}

/// `D₁L_d(a, b)` and `D₂L_d(a, b)` for any scalar type (used with nested duals for exact
/// second derivatives of the transcription).
pub fn ld_slots_generic<S, T, const N: usize>(
    sys: &S,
    a: &[T; N],
    b: &[T; N],
    h: f64,
    p: &[f64],
) -> ([T; N], [T; N])
where
    S: LagrangianSystem<N> + ?Sized,
    T: Real,
{
    let mut c = [T::zero(); N];
    let mut v = [T::zero(); N];
    for i in 0..N {
        c[i] = (a[i] + b[i]) * 0.5;
        v[i] = (b[i] - a[i]) / h;
    }
    let (lq, lv) = sys.lagrangian_gradient(&c, &v, p);
    let mut d1 = [T::zero(); N];
    let mut d2 = [T::zero(); N];
    for i in 0..N {
        d1[i] = lq[i] * (h / 2.0) - lv[i];
        d2[i] = lq[i] * (h / 2.0) + lv[i];
    }
    (d1, d2)
}

/// Solve `A x = b` for a small fixed-size matrix (partial pivoting); `None` if singular.
#[inline]
pub fn solve<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    let arr: [[f64; N]; N] = std::array::from_fn(|i| std::array::from_fn(|j| a[(i, j)]));
    crate::mechanics::solve_small(arr, (*b).into()).map(SVector::from)
}

/// `(h/2) B u` for a row-major `N × m` matrix `B`.
#[inline]
pub fn half_force<const N: usize>(b: &[f64], u: &[f64], h: f64) -> SVector<f64, N> {
    let m = u.len();
    SVector::<f64, N>::from_fn(|i, _| {
        let mut s = 0.0;
        for j in 0..m {
            s += b[i * m + j] * u[j];
        }
        0.5 * h * s
    })
}

#[cfg(test)]
mod tests_slots {
    use super::*;
    use crate::ad::Dual;
    use crate::mechanics::robot_arm::TwoLinkArm;

    /// The analytic blocks agree with automatic differentiation of the generic slots.
    #[test]
    fn blocks_match_generic_slots() {
        let arm = TwoLinkArm::default();
        let p = [1.0, 1.002, 1.0, 1.1];
        let (a, b, h) = ([0.3, -0.8], [0.35, -0.7], 0.05);
        let blk = ld_blocks(&arm, &a, &b, h, &p);
        for dir in 0..4 {
            let seed = |x: &[f64; 2], off: usize| {
                [0, 1].map(|i| Dual::new(x[i], if dir == off + i { 1.0 } else { 0.0 }))
            };
            let (d1, d2) = ld_slots_generic(&arm, &seed(&a, 0), &seed(&b, 2), h, &p);
            for i in 0..2 {
                assert!((d1[i].re - blk.d1[i]).abs() < 1e-13);
                assert!((d2[i].re - blk.d2[i]).abs() < 1e-13);
                let (e1, e2) = if dir < 2 {
                    (blk.d11[(i, dir)], blk.d21[(i, dir)])
                } else {
                    (blk.d12[(i, dir - 2)], blk.d22[(i, dir - 2)])
                };
                assert!((d1[i].eps - e1).abs() < 1e-11, "d1 dir {dir}");
                assert!((d2[i].eps - e2).abs() < 1e-11, "d2 dir {dir}");
            }
        }
    }
}

#[cfg(test)]
mod tests;

/// `max_i |x_i|`, infinite when an entry is NaN (`f64::max` would drop it).
pub(crate) fn max_abs(x: impl IntoIterator<Item = f64>) -> f64 {
    x.into_iter().fold(0.0_f64, |m, v| {
        if v.is_nan() {
            f64::INFINITY
        } else {
            m.max(v.abs())
        }
    })
}

/// `max_i |a_i − b_i|`, infinite when a difference is NaN.
pub(crate) fn max_abs_difference(a: &[f64], b: &[f64]) -> f64 {
    max_abs(a.iter().zip(b).map(|(x, y)| x - y))
}
