//! The continuous-time replay of discrete controls: how far the discrete motion is from the
//! motion of the continuous system under the same forces.
//!
//! The controls `u_k` act on `[t_k, t_{k+1})` as constant forces `B u_k` (the forcing the
//! discrete forces `f_k^± = (h/2) B u_k` approximate). The continuous Euler–Lagrange
//! equations of `L = ½q̇ᵀM(q)q̇ − V(q)`,
//!
//! ```text
//!   M(q) q̈ = B u − Ṁ q̇ + ½ [q̇ᵀ ∂ᵢM q̇]ᵢ − ∇V,      Ṁ = Σₖ ∂ₖM q̇ₖ
//! ```
//!
//! are integrated from `(q₀, q̇₀)` by the classical Runge–Kutta method with `s` substeps per
//! interval (error `O((h/s)⁴)`), once with `s` = [`SUBSTEPS`] and once with `2s`; their
//! difference estimates the replay's own error. The report compares the replay with the
//! discrete nodes (`max_k |q(t_k) − q_k|∞`) and gives its end `(q(t_f), q̇(t_f))`, where the
//! caller evaluates the terminal residual. The discrete motion converges to the continuous
//! one as `O(h²)` (the midpoint rule is second order), so the gap says whether `K` resolves
//! the motion; a gap of the motion's own size says it does not, even when the forward
//! simulation reproduces the nodes ([`super::resolution`]).

use serde::Serialize;

use crate::mechanics::{solve_small, LagrangianSystem};

/// Runge–Kutta substeps per interval of the first replay (the second uses twice as many).
pub const SUBSTEPS: usize = 32;

/// A continuous-time replay of discrete controls (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Replay {
    /// `max_k |q(t_k) − q_k|∞` over the nodes, in the units of the coordinates (`∞` when the
    /// replay met a singular mass matrix or a non-finite value).
    pub max_node_gap: f64,
    /// The replay's final configuration `q(t_f)`.
    pub q_final: Vec<f64>,
    /// The replay's final velocity `q̇(t_f)`.
    pub qdot_final: Vec<f64>,
    /// `max |q_s − q_2s|∞` over the nodes: the replay's own error estimate.
    pub accuracy: f64,
}

/// `q̈` of the continuous Euler–Lagrange equations (module docs) at `(q, v)` under the
/// generalized force `f = B u`; `None` when `M(q)` is singular or a value is not finite.
fn acceleration<S: LagrangianSystem<N>, const N: usize>(
    sys: &S,
    q: &[f64; N],
    v: &[f64; N],
    f: &[f64; N],
    params: &[f64],
) -> Option<[f64; N]> {
    let d = sys.derivatives(q, params);
    let mut rhs = *f;
    for i in 0..N {
        let mut mdot_v = 0.0;
        let mut quad = 0.0;
        for j in 0..N {
            for k in 0..N {
                mdot_v += d.dm[k][i][j] * v[k] * v[j];
                quad += v[j] * d.dm[i][j][k] * v[k];
            }
        }
        rhs[i] += -mdot_v + 0.5 * quad - d.dv[i];
    }
    let a = solve_small(d.m, rhs)?;
    a.iter().all(|x| x.is_finite()).then_some(a)
}

/// The nodes `q(t_0) … q(t_K)` and the final velocity of one replay with `s` substeps.
#[allow(clippy::too_many_arguments)]
fn integrate<S: LagrangianSystem<N>, const N: usize>(
    sys: &S,
    q0: &[f64; N],
    qdot0: &[f64; N],
    u: &[f64],
    b: &[f64],
    params: &[f64],
    h: f64,
    s: usize,
) -> Option<(Vec<[f64; N]>, [f64; N])> {
    let m = b.len().checked_div(N).unwrap_or(0);
    let intervals = u.len().checked_div(m).unwrap_or(0);
    let (mut q, mut v) = (*q0, *qdot0);
    let mut nodes = Vec::with_capacity(intervals + 1);
    nodes.push(q);
    let dt = h / s as f64;
    let add = |x: &[f64; N], y: &[f64; N], c: f64| -> [f64; N] {
        std::array::from_fn(|i| x[i] + c * y[i])
    };
    for k in 0..intervals {
        let uk = &u[k * m..(k + 1) * m];
        let f: [f64; N] = std::array::from_fn(|i| (0..m).map(|j| b[i * m + j] * uk[j]).sum());
        for _ in 0..s {
            let a1 = acceleration(sys, &q, &v, &f, params)?;
            let (q2, v2) = (add(&q, &v, dt / 2.0), add(&v, &a1, dt / 2.0));
            let a2 = acceleration(sys, &q2, &v2, &f, params)?;
            let (q3, v3) = (add(&q, &v2, dt / 2.0), add(&v, &a2, dt / 2.0));
            let a3 = acceleration(sys, &q3, &v3, &f, params)?;
            let (q4, v4) = (add(&q, &v3, dt), add(&v, &a3, dt));
            let a4 = acceleration(sys, &q4, &v4, &f, params)?;
            for i in 0..N {
                q[i] += dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
                v[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
            }
        }
        nodes.push(q);
    }
    Some((nodes, v))
}

/// `max_k |a_k − b_k|∞` over the nodes.
fn gap<const N: usize>(a: &[[f64; N]], b: &[[f64; N]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| super::max_abs_difference(x, y))
        .fold(0.0, f64::max)
}

/// Replay the controls `u` (`K × m`, step `h`) of discrete nodes `q` (`K + 1`) in continuous
/// time from `(q0, qdot0)` with parameters `params` (module docs).
pub fn replay<S: LagrangianSystem<N>, const N: usize>(
    sys: &S,
    q0: &[f64; N],
    qdot0: &[f64; N],
    u: &[f64],
    params: &[f64],
    h: f64,
    q: &[[f64; N]],
) -> Replay {
    let mut b = vec![0.0; N * sys.num_controls()];
    sys.input_matrix(params, &mut b);
    let coarse = integrate(sys, q0, qdot0, u, &b, params, h, SUBSTEPS);
    let fine = integrate(sys, q0, qdot0, u, &b, params, h, 2 * SUBSTEPS);
    match (coarse, fine) {
        (Some((qc, _)), Some((qf, vf))) => Replay {
            max_node_gap: gap(&qf, q),
            q_final: qf.last().map_or_else(Vec::new, |x| x.to_vec()),
            qdot_final: vf.to_vec(),
            accuracy: gap(&qc, &qf),
        },
        _ => Replay {
            max_node_gap: f64::INFINITY,
            q_final: vec![f64::NAN; N],
            qdot_final: vec![f64::NAN; N],
            accuracy: f64::INFINITY,
        },
    }
}
