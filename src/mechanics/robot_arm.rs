//! The two-link manipulator of the paper, in a vertical plane.
//!
//! Absolute angles `θ₁, θ₂` counterclockwise from the positive horizontal axis; uniform rods of
//! mass `mᵢ` and length `Lᵢ`, centre of mass at mid-link, inertia about it `Jᵢ = mᵢLᵢ²/12`:
//!
//! ```text
//!     M₁₁ = m₁L₁²/4 + m₂L₁² + J₁ = (m₁/3 + m₂) L₁²
//!     M₂₂ = m₂L₂²/4 + J₂         = m₂L₂²/3
//!     M₁₂ = ½ m₂ L₁ L₂ cos(θ₁ − θ₂)
//!     V   = (m₁/2 + m₂) g L₁ sin θ₁ + (m₂/2) g L₂ sin θ₂
//!     f   = B u,  B = [[1, −1], [0, 1]],  u = (τ₁, τ₂)
//! ```
//!
//! (`τ₁` acts at the base, `τ₂` at the joint between the links; with absolute angles the joint
//! torque enters both equations.) Parameters, in order: `p = (L₁, L₂, m₁, m₂)`.
//! The tip is `(L₁cos θ₁ + L₂cos θ₂, L₁sin θ₁ + L₂sin θ₂)`, its velocity the time derivative.

use super::{LagDerivLanes, LagDerivs, LagrangianSystem, LaneKernel, MechDerivs, Task};
use crate::ad::Real;
use crate::lanes::{self, SinCos, L4, LANES};

/// Gravity in m/s².
pub const G: f64 = 9.81;

/// The two-link arm (see the module docs). `g` is gravity in m/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    /// Gravitational acceleration `g` (m/s²; [`G`] by default).
    pub g: f64,
}

impl Default for TwoLinkArm {
    fn default() -> Self {
        TwoLinkArm { g: G }
    }
}

/// Nominal parameters `(L₁, L₂, m₁, m₂) = (1, 1, 1, 1)`.
pub const NOMINAL: [f64; 4] = [1.0, 1.0, 1.0, 1.0];

impl LagrangianSystem<2> for TwoLinkArm {
    fn num_controls(&self) -> usize {
        2
    }

    fn param_names(&self) -> Vec<String> {
        ["L1", "L2", "m1", "m2"].map(String::from).to_vec()
    }

    fn mass_matrix<T: Real>(&self, q: &[T; 2], p: &[f64]) -> [[T; 2]; 2] {
        let (l1, l2, m1, m2) = (p[0], p[1], p[2], p[3]);
        let m11 = T::cst((m1 / 3.0 + m2) * l1 * l1);
        let m22 = T::cst(m2 * l2 * l2 / 3.0);
        let m12 = (q[0] - q[1]).cos() * (m2 * l1 * l2 * 0.5);
        [[m11, m12], [m12, m22]]
    }

    fn potential<T: Real>(&self, q: &[T; 2], p: &[f64]) -> T {
        let (l1, l2, m1, m2) = (p[0], p[1], p[2], p[3]);
        q[0].sin() * ((m1 * 0.5 + m2) * l1 * self.g) + q[1].sin() * (m2 * l2 * (0.5 * self.g))
    }

    fn input_matrix(&self, _p: &[f64], b: &mut [f64]) {
        b.copy_from_slice(&[1.0, -1.0, 0.0, 1.0]);
    }

    /// Hand-coded: only `M₁₂` depends on `q`, through `θ₁ − θ₂`.
    fn derivatives(&self, q: &[f64; 2], p: &[f64]) -> MechDerivs<2> {
        let (l1, l2, m1, m2) = (p[0], p[1], p[2], p[3]);
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        // sin and cos of θ₁ − θ₂ from those of θ₁ and θ₂ (two trigonometric calls, not three)
        let (s, c) = (s1 * c2 - c1 * s2, c1 * c2 + s1 * s2);
        let k = 0.5 * m2 * l1 * l2;
        let m12 = k * c;
        let d12 = [-k * s, k * s];
        let dd = -k * c; // ∂²/∂θ₁² = ∂²/∂θ₂² = −k cos, mixed = +k cos
        let mut d = MechDerivs::zero();
        d.m = [[(m1 / 3.0 + m2) * l1 * l1, m12], [m12, m2 * l2 * l2 / 3.0]];
        for kq in 0..2 {
            d.dm[kq][0][1] = d12[kq];
            d.dm[kq][1][0] = d12[kq];
        }
        let d2 = [[dd, -dd], [-dd, dd]];
        for a in 0..2 {
            for b in 0..2 {
                d.d2m[a][b][0][1] = d2[a][b];
                d.d2m[a][b][1][0] = d2[a][b];
            }
        }
        let a1 = (0.5 * m1 + m2) * l1 * self.g;
        let a2 = 0.5 * m2 * l2 * self.g;
        d.dv = [a1 * c1, a2 * c2];
        d.d2v = [[-a1 * s1, 0.0], [0.0, -a2 * s2]];
        d
    }

    /// The contraction of [`Self::derivatives`] with `v`, written out (only `M₁₂` depends on
    /// `q`, through `θ₁ − θ₂`): with `k = ½m₂l₁l₂`, `d = (−k s, k s)`, `e = −k c`,
    ///
    /// ```text
    ///   L_q = v₁v₂ d − ∇V    L_v = M v    (L_qv)_i = (d_i v₂, d_i v₁)
    ///   L_qq = v₁v₂ e [[1, −1], [−1, 1]] − ∇²V
    /// ```
    fn lagrangian_derivatives(&self, q: &[f64; 2], v: &[f64; 2], p: &[f64]) -> LagDerivs<2> {
        let (l1, l2, m1, m2) = (p[0], p[1], p[2], p[3]);
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s, c) = (s1 * c2 - c1 * s2, c1 * c2 + s1 * s2);
        let k = 0.5 * m2 * l1 * l2;
        let m = [
            [(m1 / 3.0 + m2) * l1 * l1, k * c],
            [k * c, m2 * l2 * l2 / 3.0],
        ];
        let d = [-k * s, k * s];
        let a1 = (0.5 * m1 + m2) * l1 * self.g;
        let a2 = 0.5 * m2 * l2 * self.g;
        let vv = v[0] * v[1];
        let e = -k * c * vv;
        LagDerivs {
            lq: [vv * d[0] - a1 * c1, vv * d[1] - a2 * c2],
            lv: [
                m[0][0] * v[0] + m[0][1] * v[1],
                m[1][0] * v[0] + m[1][1] * v[1],
            ],
            lqq: [[e + a1 * s1, -e], [-e, e + a2 * s2]],
            lqv: [[d[0] * v[1], d[0] * v[0]], [d[1] * v[1], d[1] * v[0]]],
            m,
        }
    }

    fn lanes(&self) -> Option<&dyn LaneKernel<2>> {
        Some(self)
    }
}

impl LaneKernel<2> for TwoLinkArm {
    /// [`LagrangianSystem::lagrangian_derivatives`] lane by lane with the lanes' polynomial `sin`/`cos`
    /// ([`crate::lanes::sin_cos`], or from the previous call's by the angle-addition formulas,
    /// [`crate::lanes::sin_cos_near`]); the same formulas in the same order of operations.
    fn lagrangian_derivatives_lanes(
        &self,
        q: &[L4; 2],
        v: &[L4; 2],
        p: [&[f64]; LANES],
        trig: &mut [SinCos; 2],
        d: &mut LagDerivLanes<2>,
    ) {
        let (s1, c1) = lanes::sin_cos_near(q[0], &mut trig[0]);
        let (s2, c2) = lanes::sin_cos_near(q[1], &mut trig[1]);
        let par = |i: usize| -> L4 { std::array::from_fn(|l| p[l][i]) };
        let (l1, l2, m1, m2) = (par(0), par(1), par(2), par(3));
        let g = self.g;
        for l in 0..LANES {
            let (l1, l2, m1, m2) = (l1[l], l2[l], m1[l], m2[l]);
            let (s1, c1, s2, c2) = (s1[l], c1[l], s2[l], c2[l]);
            let (s, c) = (s1 * c2 - c1 * s2, c1 * c2 + s1 * s2);
            let k = 0.5 * m2 * l1 * l2;
            let m00 = (m1 / 3.0 + m2) * l1 * l1;
            let m01 = k * c;
            let m11 = m2 * l2 * l2 / 3.0;
            let (dd0, dd1) = (-k * s, k * s);
            let a1 = (0.5 * m1 + m2) * l1 * g;
            let a2 = 0.5 * m2 * l2 * g;
            let (v0, v1) = (v[0][l], v[1][l]);
            let vv = v0 * v1;
            let e = -k * c * vv;
            d.lq[0][l] = vv * dd0 - a1 * c1;
            d.lq[1][l] = vv * dd1 - a2 * c2;
            d.lv[0][l] = m00 * v0 + m01 * v1;
            d.lv[1][l] = m01 * v0 + m11 * v1;
            d.lqq[0][0][l] = e + a1 * s1;
            d.lqq[0][1][l] = -e;
            d.lqq[1][0][l] = -e;
            d.lqq[1][1][l] = e + a2 * s2;
            d.lqv[0][0][l] = dd0 * v1;
            d.lqv[0][1][l] = dd0 * v0;
            d.lqv[1][0][l] = dd1 * v1;
            d.lqv[1][1][l] = dd1 * v0;
            d.m[0][0][l] = m00;
            d.m[0][1][l] = m01;
            d.m[1][0][l] = m01;
            d.m[1][1][l] = m11;
        }
    }
}

/// Tip position for any scalar type.
pub fn tip<T: Real>(q: &[T; 2], p: &[f64]) -> [T; 2] {
    [
        q[0].cos() * p[0] + q[1].cos() * p[1],
        q[0].sin() * p[0] + q[1].sin() * p[1],
    ]
}

/// Tip velocity for any scalar type.
pub fn tip_velocity<T: Real>(q: &[T; 2], qdot: &[T; 2], p: &[f64]) -> [T; 2] {
    [
        -(qdot[0] * q[0].sin() * p[0]) - qdot[1] * q[1].sin() * p[1],
        qdot[0] * q[0].cos() * p[0] + qdot[1] * q[1].cos() * p[1],
    ]
}

/// Task: tip at `target` with velocity `target_velocity` (the paper's `x_ref`).
/// Residual `r = (tip − target, tip velocity − target velocity)`, four components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipTask {
    /// The tip's target position `(x, y)` at `t_f` (m).
    pub target: [f64; 2],
    /// The tip's target velocity `(ẋ, ẏ)` at `t_f` (m/s; zeros for at rest).
    pub target_velocity: [f64; 2],
}

impl Task<2> for TipTask {
    fn dim(&self) -> usize {
        4
    }
    fn component_names(&self) -> Vec<String> {
        ["tip_x", "tip_y", "tip_vx", "tip_vy"]
            .map(String::from)
            .to_vec()
    }
    fn residual<T: Real>(&self, q: &[T; 2], qdot: &[T; 2], p: &[f64], out: &mut [T]) {
        let x = tip(q, p);
        let v = tip_velocity(q, qdot, p);
        out[0] = x[0] - self.target[0];
        out[1] = x[1] - self.target[1];
        out[2] = v[0] - self.target_velocity[0];
        out[3] = v[1] - self.target_velocity[1];
    }
}

/// The two inverse-kinematics solutions `(θ₁, θ₂)` putting the tip at `target`
/// (elbow one way, then the other), or `None` if out of reach.
pub fn inverse_kinematics(target: [f64; 2], l1: f64, l2: f64) -> Option<[[f64; 2]; 2]> {
    let (x, y) = (target[0], target[1]);
    let r2 = x * x + y * y;
    let c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2); // cos of the relative angle
    if !(-1.0..=1.0).contains(&c) {
        return None;
    }
    let mut out = [[0.0; 2]; 2];
    for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
        let rel = sign * c.acos(); // θ₂ − θ₁
        let t1 = y.atan2(x) - (l2 * rel.sin()).atan2(l1 + l2 * rel.cos());
        out[k] = [t1, t1 + rel];
    }
    Some(out)
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_written_out_lagrangian_derivatives_match_the_generic_contraction() {
        let arm = TwoLinkArm::default();
        let p = [1.003, 0.996, 1.02, 0.97];
        for (q, v) in [
            ([0.3, -1.2], [0.7, -2.1]),
            ([-2.5, 1.9], [-1.3, 0.4]),
            ([0.0, 0.0], [0.0, 0.0]),
        ] {
            let a = arm.lagrangian_derivatives(&q, &v, &p);
            let b = LagDerivs::from_mech(&arm.derivatives(&q, &p), &v);
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-14 * (1.0 + y.abs());
            for i in 0..2 {
                assert!(
                    close(a.lq[i], b.lq[i]) && close(a.lv[i], b.lv[i]),
                    "{q:?} {v:?}"
                );
                for j in 0..2 {
                    assert!(close(a.lqq[i][j], b.lqq[i][j]), "lqq {i}{j}: {a:?} {b:?}");
                    assert!(close(a.lqv[i][j], b.lqv[i][j]), "lqv {i}{j}: {a:?} {b:?}");
                    assert!(close(a.m[i][j], b.m[i][j]));
                }
            }
        }
    }

    use super::*;
    use crate::mechanics::derivatives_by_ad;

    #[test]
    fn hand_coded_derivatives_match_automatic_ones() {
        let arm = TwoLinkArm::default();
        let p = [1.003, 0.998, 1.2, 0.9];
        for q in [[0.3, -1.1], [-1.2, -2.9], [2.0, 0.4]] {
            let a = arm.derivatives(&q, &p);
            let b = derivatives_by_ad(&arm, &q, &p);
            let close = |x: f64, y: f64| (x - y).abs() < 1e-13;
            for i in 0..2 {
                assert!(close(a.dv[i], b.dv[i]));
                for j in 0..2 {
                    assert!(close(a.m[i][j], b.m[i][j]));
                    assert!(close(a.d2v[i][j], b.d2v[i][j]));
                    for k in 0..2 {
                        assert!(close(a.dm[k][i][j], b.dm[k][i][j]));
                        for l in 0..2 {
                            assert!(close(a.d2m[k][l][i][j], b.d2m[k][l][i][j]));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn inverse_kinematics_reaches_the_target_on_both_branches() {
        let sols = inverse_kinematics([0.0, 1.5], 1.0, 1.0).unwrap();
        for q in sols {
            let t = tip(&q, &NOMINAL);
            assert!((t[0]).abs() < 1e-12 && (t[1] - 1.5).abs() < 1e-12, "{q:?}");
        }
        // The paper's branch: θ = (0.8481, 2.2935).
        assert!(sols
            .iter()
            .any(|q| (q[0] - 0.8481).abs() < 1e-4 && (q[1] - 2.2935).abs() < 1e-4));
        assert!(inverse_kinematics([0.0, 2.5], 1.0, 1.0).is_none());
    }
}
