//! Is a discrete solution a motion? The check of a DMOC solution against the forward
//! integrator (`docs/resolution.md`).
//!
//! DMOC imposes the forced discrete Euler–Lagrange equations
//! `D₂L_d(q_{k−1}, q_k) + D₁L_d(q_k, q_{k+1}) + f_{k−1}⁺ + f_k⁻ = 0` as constraints. Every
//! solution of the NLP satisfies them, but for a step `h` too long for the motion an equation
//! has roots far from the continuation of the motion (module docs of the integrator): the
//! solver may land on such a root, and its "optimal" nodes are then no motion of the system.
//! The forward integrator refuses those roots (it follows the branch of its predictor), so the
//! solution is *resolved* when the forward simulation of its controls from `(q₀, q̇₀)` with
//! the same parameters gives the same nodes:
//!
//! ```text
//!   gap = max_k |q_k^sim − q_k|∞ ≤ tol = RESOLUTION_TOL · max(1, range),
//!   range = max_i (max_k q_k,i − min_k q_k,i)          (the motion's range)
//! ```
//!
//! and the mass matrix `M(q_k)` is positive definite (a Cholesky factorization succeeds) at
//! every node. A motion that amplifies small errors (an inverted pendulum near the top) parts
//! from nodes that satisfy the equations only to the solver's tolerance by more than `tol`
//! although every step is on the near root; so the check is also made step by step, one step
//! of the forward integrator from every node `q_k` with its DMOC momentum
//! `p_k = D₂L_d(q_{k−1}, q_k) + f_{k−1}⁺` (`p₀ = M(q₀)q̇₀`):
//!
//! ```text
//!   step gap = max_k |Φ_h(q_k, p_k; u_k) − q_{k+1}|∞ ≤ tol
//! ```
//!
//! A far root fails it (the forward step lands on the near root, an order-one distance away);
//! a conditioning gap does not. The solution is resolved when either test holds. Alongside,
//! the regime of every step is estimated from the nodes,
//!
//! ```text
//!   η_k = ‖h M⁻¹((h/4) L_qq + ½(L_qv − L_vq))‖∞   at (c, v) = ((q_k + q_{k+1})/2, (q_{k+1} − q_k)/h),
//! ```
//!
//! the size of the part of the Newton matrix `D₁₂L_d = −M/h + (h/4)L_qq + ½(L_qv − L_vq)` that
//! is not `−M/h` (of the order of `(hω)² + h|v||M⁻¹∂M|`; the row-sum norm makes it an upper
//! estimate: 0.74 for the paper's arm). Newton from a predictor is safe for `η ≪ 1`; the
//! estimate is information, not the test (the four-link arm resolves at `η = 4.9` with its
//! steps bounded). Above [`ETA_BOUND`] an unresolved solution is advised
//! `K' = ⌈K · η_max / ETA_BOUND⌉` intervals (linear in `h`, which over-covers the `(hω)²`
//! part), and in any case `ocp.max_step_change`, the bound that keeps the solver on the near
//! roots ([`crate::dmoc::OcpSpec::max_step_change`]).

use nalgebra::SMatrix;
use serde::Serialize;

use super::{max_abs_difference, Trajectory, VariationalIntegrator};
use crate::mechanics::{cholesky_check, LagrangianSystem};

/// Relative tolerance of the node gap (of the motion's range, at least 1).
pub const RESOLUTION_TOL: f64 = 1e-8;

/// The regime bound: steps with `η` above it are advised more intervals.
pub const ETA_BOUND: f64 = 1.0;

/// The outcome of the check of a DMOC solution against the forward integrator (module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Resolution {
    /// Whether the forward simulation reproduces the nodes and `M` is positive definite at
    /// every node.
    pub resolved: bool,
    /// `max_k |q_k^sim − q_k|∞` (`∞` when the simulation failed), in the units of the
    /// coordinates.
    pub max_node_gap: f64,
    /// The tolerance the gap is held to, `RESOLUTION_TOL · max(1, range)`.
    pub tolerance: f64,
    /// The first step `k` (from `q_k` to `q_{k+1}`) after which the simulation parts from the
    /// nodes, or where it failed; `None` when it does not part.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parted_at_step: Option<usize>,
    /// Why the forward simulation failed, when it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simulation_error: Option<String>,
    /// `max_k |Φ_h(q_k, p_k; u_k) − q_{k+1}|∞`: one forward step from every node (module
    /// docs; `∞` when a step fails).
    pub max_step_gap: f64,
    /// The first node where `M(q_k)` is not positive definite, when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub indefinite_mass_at_node: Option<usize>,
    /// The largest regime estimate `η_k` over the steps of the nodes.
    pub max_eta: f64,
    /// The step of `max_eta`.
    pub max_eta_step: usize,
    /// The largest change of a coordinate in one step, `max_k |q_{k+1} − q_k|∞`.
    pub max_step_change: f64,
    /// What the model check says at the first node or midpoint where the model fails (its
    /// expression's key and the configuration, from the application layer), when it does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_error: Option<String>,
    /// Intervals that would bring `η_max` to [`ETA_BOUND`] (`⌈K η_max / ETA_BOUND⌉`), for an
    /// unresolved solution with `η_max` above it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub advised_intervals: Option<usize>,
}

impl Resolution {
    /// One line for people: what was found and, when unresolved, what to do.
    pub fn summary(&self) -> String {
        let regime = format!(
            "regime eta = {:.2} at step {} (bound {ETA_BOUND}), largest step change {:.3}",
            self.max_eta, self.max_eta_step, self.max_step_change
        );
        if self.resolved && self.max_node_gap <= self.tolerance {
            return format!(
                "nodes = forward simulation to {:.1e} (tolerance {:.1e}); {regime}",
                self.max_node_gap, self.tolerance
            );
        }
        if self.resolved {
            return format!(
                "nodes = forward simulation step by step to {:.1e} (tolerance {:.1e}; from q0 \
                 the motion amplifies the solver's residuals to {:.1e}); {regime}",
                self.max_step_gap, self.tolerance, self.max_node_gap
            );
        }
        if let Some(e) = &self.model_error {
            // a model that fails along the motion: its expressions are the remedy, not the step
            return format!(
                "NOT a motion of the system: {e}; a mass matrix is positive definite and every \
                 expression finite at every configuration the motion passes"
            );
        }
        let why = if let Some(k) = self.indefinite_mass_at_node {
            format!("the mass matrix is not positive definite at node {k}")
        } else if let Some(e) = &self.simulation_error {
            format!("the forward simulation of the controls fails: {e}")
        } else {
            format!(
                "the forward simulation of the controls parts from the nodes after step {} \
                 (largest gap {:.3e}, tolerance {:.1e})",
                self.parted_at_step.unwrap_or(0),
                self.max_node_gap,
                self.tolerance
            )
        };
        let advice = match self.advised_intervals {
            Some(k) => format!(
                "; bound the steps with ocp.max_step_change (docs/resolution.md) or try \
                 ocp.intervals >= {k}"
            ),
            None => "; bound the steps with ocp.max_step_change (docs/resolution.md) or use \
                     more ocp.intervals"
                .to_string(),
        };
        format!("NOT a motion of the system: {why}; {regime}{advice}")
    }
}

/// Check the nodes `q` (`K + 1`) of a DMOC solution with controls `u` (`K × m`) against the
/// forward simulation from `(q0, qdot0)` with parameters `params` (module docs).
pub fn check<S, const N: usize>(
    integ: &VariationalIntegrator<'_, S, N>,
    q0: &[f64; N],
    qdot0: &[f64; N],
    u: &[f64],
    params: &[f64],
    q: &[[f64; N]],
) -> Resolution
where
    S: LagrangianSystem<N>,
{
    let k_steps = q.len().saturating_sub(1);
    let h = integ.h;
    let mut range = 0.0_f64;
    for i in 0..N {
        let (lo, hi) = q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x[i]), hi.max(x[i]))
            });
        if hi >= lo {
            range = range.max(hi - lo);
        }
    }
    let tolerance = RESOLUTION_TOL * range.max(1.0);

    let mut traj = Trajectory::new(k_steps, integ.m);
    let sim = integ.simulate(q0, qdot0, u, params, &mut traj);
    let mut max_node_gap = 0.0_f64;
    let mut parted_at_step = None;
    let mut simulation_error = None;
    match sim {
        Ok(()) => {
            for (k, (a, b)) in traj.q.iter().zip(q).enumerate() {
                let gap = max_abs_difference(a, b);
                if gap > tolerance && parted_at_step.is_none() {
                    parted_at_step = Some(k.saturating_sub(1));
                }
                max_node_gap = max_node_gap.max(gap);
            }
        }
        Err(e) => {
            max_node_gap = f64::INFINITY;
            parted_at_step = Some(e.step());
            simulation_error = Some(e.to_string());
        }
    }

    // one forward step from every node with its DMOC momentum
    let mut one = Trajectory::new(1, integ.m);
    let mut b = vec![0.0; N * integ.m];
    integ.sys.input_matrix(params, &mut b);
    let mut p = crate::mechanics::mass_times(integ.sys, q0, qdot0, params);
    let mut max_step_gap = 0.0_f64;
    for k in 0..k_steps {
        let uk = &u[k * integ.m..(k + 1) * integ.m];
        let v = integ.velocity(&q[k], &p, params);
        let gap = match integ.simulate(&q[k], &v, uk, params, &mut one) {
            Ok(()) => max_abs_difference(&one.q[1], &q[k + 1]),
            Err(_) => f64::INFINITY,
        };
        max_step_gap = max_step_gap.max(gap);
        let blocks = super::ld_blocks(integ.sys, &q[k], &q[k + 1], h, params);
        p = (blocks.d2 + super::half_force::<N>(&b, uk, h)).into();
    }

    let indefinite_mass_at_node = q.iter().position(|x| {
        let m = integ.sys.mass_matrix(x, params);
        !m.iter().flatten().all(|v| v.is_finite()) || cholesky_check(&m).is_err()
    });

    let (mut max_eta, mut max_eta_step, mut max_step_change) = (0.0_f64, 0, 0.0_f64);
    for k in 0..k_steps {
        let (a, b) = (&q[k], &q[k + 1]);
        let eta = eta(integ.sys, a, b, h, params);
        if eta > max_eta || eta.is_nan() {
            max_eta = if eta.is_nan() { f64::INFINITY } else { eta };
            max_eta_step = k;
        }
        max_step_change = max_step_change.max(max_abs_difference(a, b));
    }
    let resolved = (parted_at_step.is_none() || max_step_gap <= tolerance)
        && indefinite_mass_at_node.is_none();
    let advised_intervals = (!resolved && max_eta > ETA_BOUND && max_eta.is_finite())
        .then(|| ((k_steps as f64) * max_eta / ETA_BOUND).ceil() as usize);
    Resolution {
        resolved,
        max_node_gap,
        tolerance,
        max_step_gap,
        parted_at_step,
        simulation_error,
        indefinite_mass_at_node,
        max_eta,
        max_eta_step,
        max_step_change,
        model_error: None,
        advised_intervals,
    }
}

/// `η = ‖h M⁻¹((h/4) L_qq + ½(L_qv − L_vq))‖∞` of the step `(a, b)` (`∞` when `M` at the
/// midpoint is singular).
fn eta<S, const N: usize>(sys: &S, a: &[f64; N], b: &[f64; N], h: f64, p: &[f64]) -> f64
where
    S: LagrangianSystem<N>,
{
    let c: [f64; N] = std::array::from_fn(|i| 0.5 * (a[i] + b[i]));
    let v: [f64; N] = std::array::from_fn(|i| (b[i] - a[i]) / h);
    let d = sys.lagrangian_derivatives(&c, &v, p);
    let m = SMatrix::<f64, N, N>::from_fn(|i, j| d.m[i][j]);
    let e = SMatrix::<f64, N, N>::from_fn(|i, j| {
        (h / 4.0) * d.lqq[i][j] + 0.5 * (d.lqv[i][j] - d.lqv[j][i])
    });
    let mut norm = [0.0_f64; N];
    for j in 0..N {
        let Some(x) = super::solve(&m, &e.column(j).into_owned()) else {
            return f64::INFINITY;
        };
        for i in 0..N {
            norm[i] += (h * x[i]).abs();
        }
    }
    norm.into_iter().fold(0.0_f64, f64::max)
}
