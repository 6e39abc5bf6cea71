//! The integrator and its adjoint for [`LANES`] samples at once (structure of arrays), for
//! systems with a vectorized [`LaneKernel::lagrangian_derivatives_lanes`] (the robot
//! arm).
//!
//! # Forward: one Newton iteration for all lanes
//!
//! Every lane solves its own step equation `R(b) = p_k + D₁L_d(q_k, b) + f_k⁻ = 0` from its
//! own predictor (always [`super::Guess::Follow`], the sampled objectives' model) with the
//! iteration of [`super::integrator`]: the lanes evaluate `L_d`'s blocks together
//! ([`lane_trial`], the slot formulas of [`super`]), and each lane runs until its own
//! criterion holds (masked convergence):
//!
//! ```text
//!   converged:  |R|∞ ≤ tol·max(1, |p_k|∞)  or  |R|∞ ≤ 16ε(|p_k| + |L_v| + (h/2)|L_q| + |f|)
//!               or |δ|∞ ≤ 4ε max(|b|∞, |b − q_k|∞)                          (δ = D₁₂⁻¹R)
//!   full step:  b ← b − δ, accepted when the next correction satisfies |δ'| ≤ Θ̄|δ| (or is
//!               at the rounding level 64ε max(|b|∞, |b − q_k|∞)) or |R(b − δ)| converged
//! ```
//!
//! exactly the criteria and the acceptance test of the scalar Newton step with `λ = 1`.
//! A lane whose full step is rejected (it would need damping), whose matrix is singular,
//! which meets a non-finite number or runs out of iterations leaves the lane sweep: its
//! sample is simulated again by the scalar integrator ([`LaneOutcome::Scalar`]), which damps,
//! continues or reports the error. So every lane's trajectory satisfies the same convergence
//! criterion as a scalar run of that sample from the same predictor; the two differ by
//! rounding only (the lanes' polynomial `sin`/`cos`, taken by the angle-addition formulas
//! from the previous evaluation in the Newton trials, [`crate::lanes::sin_cos_near`]; the
//! order of a few operations), i.e. by less than the Newton tolerance, not bitwise. A lane's
//! numbers depend on its own sample alone, not on the other lanes of its chunk.
//!
//! # Backward: the adjoint of all lanes and several seeds
//!
//! [`backward_lanes`] runs the sweep of [`super::adjoint`] for `R` seeds `(∂Φᵣ/∂q_K,
//! ∂Φᵣ/∂p_K)` of every lane at once, with `D₁₂⁻ᵀ` inverted once per lane and step
//! (`N = 2`: `D⁻¹ = adj(D)/det D`; other `N`: per lane and seed by pivoted elimination) and
//! applied to all seeds:
//!
//! ```text
//!   g = λ_q + D₂₂ᵀλ_p,  μ = D₁₂⁻ᵀ g,  ∂Φ/∂u_k = (h/2)Bᵀ(λ_p − μ),  λ_p ← −μ,  λ_q ← −D₁₁ᵀμ + D₂₁ᵀλ_p
//! ```
//!
//! The rows are written, not added (every entry of a row is one step's `∂Φ/∂u_k`).

use super::half_force;
use super::integrator::{NewtonStats, Trajectory, VariationalIntegrator};
use crate::lanes::{self, SinCos, L4, LANES};
use crate::mechanics::{mass_times, solve_small, LagDerivLanes, LagrangianSystem, LaneKernel};

/// The second slot derivatives `D₁₁L_d`, `D₁₂L_d`, `D₂₂L_d` of the lanes (of
/// [`LdBlocks`](super::LdBlocks): what the adjoint needs).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneBlocks<const N: usize> {
    pub d11: [[L4; N]; N],
    pub d12: [[L4; N]; N],
    pub d22: [[L4; N]; N],
}

impl<const N: usize> LaneBlocks<N> {
    /// The blocks (the formulas of [`super`]) from the derivatives `d` of `L` at the
    /// midpoints, step `h`.
    #[inline]
    pub(crate) fn from_derivs(d: &LagDerivLanes<N>, h: f64) -> Self {
        let mut out = LaneBlocks {
            d11: [[[0.0; LANES]; N]; N],
            d12: [[[0.0; LANES]; N]; N],
            d22: [[[0.0; LANES]; N]; N],
        };
        for i in 0..N {
            for j in 0..N {
                for l in 0..LANES {
                    let (d11, d12, d22) = second_blocks(d, h, i, j, l);
                    out.d11[i][j][l] = d11;
                    out.d12[i][j][l] = d12;
                    out.d22[i][j][l] = d22;
                }
            }
        }
        out
    }
}

/// `(D₁L_d, D₂L_d) = ((h/2)L_q − L_v, (h/2)L_q + L_v)` of the lanes.
#[inline]
fn first_blocks<const N: usize>(d: &LagDerivLanes<N>, h: f64) -> ([L4; N], [L4; N]) {
    (
        std::array::from_fn(|i| lanes::zip(d.lq[i], d.lv[i], |q, v| q * (h / 2.0) - v)),
        std::array::from_fn(|i| lanes::zip(d.lq[i], d.lv[i], |q, v| q * (h / 2.0) + v)),
    )
}

/// Entry `(i, j)` of lane `l` of `(D₁₁L_d, D₁₂L_d, D₂₂L_d)`:
/// `(h/4)L_qq ∓ (L_qv ± L_vq)/2 ± M/h`.
#[inline]
fn second_blocks<const N: usize>(
    d: &LagDerivLanes<N>,
    h: f64,
    i: usize,
    j: usize,
    l: usize,
) -> (f64, f64, f64) {
    let q4 = d.lqq[i][j][l] * (h / 4.0);
    let mh = d.m[i][j][l] / h;
    let (qv, vq) = (d.lqv[i][j][l], d.lqv[j][i][l]);
    (
        q4 - (qv + vq) * 0.5 + mh,
        q4 + (qv - vq) * 0.5 - mh,
        q4 + (qv + vq) * 0.5 + mh,
    )
}

/// What a Newton trial needs of `L_d(a, b)` for the lanes: `D₁L_d`, `D₂L_d`, `D₁₂L_d` (the
/// slot formulas of [`super`]), and the derivatives `d` of `L` they come from (kept for the
/// adjoint's blocks, [`LaneBlocks::from_derivs`], formed once per step).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneTrial<const N: usize> {
    pub d: LagDerivLanes<N>,
    pub d1: [L4; N],
    pub d2: [L4; N],
    pub d12: [[L4; N]; N],
}

impl<const N: usize> LaneTrial<N> {
    fn zero() -> Self {
        LaneTrial {
            d: LagDerivLanes::zero(),
            d1: [[0.0; LANES]; N],
            d2: [[0.0; LANES]; N],
            d12: [[[0.0; LANES]; N]; N],
        }
    }

    /// Copy lane `from` of `o` into lane `l`.
    fn set_lane(&mut self, l: usize, o: &Self, from: usize) {
        for i in 0..N {
            self.d1[i][l] = o.d1[i][from];
            self.d2[i][l] = o.d2[i][from];
            self.d.lq[i][l] = o.d.lq[i][from];
            self.d.lv[i][l] = o.d.lv[i][from];
            for j in 0..N {
                self.d12[i][j][l] = o.d12[i][j][from];
                self.d.lqq[i][j][l] = o.d.lqq[i][j][from];
                self.d.lqv[i][j][l] = o.d.lqv[i][j][from];
                self.d.m[i][j][l] = o.d.m[i][j][from];
            }
        }
    }
}

/// [`LaneTrial`] of `L_d(a, b)` for the lanes into `out` (`trig` the kernel's scratch, see
/// [`LaneKernel::lagrangian_derivatives_lanes`]).
#[inline]
pub(crate) fn lane_trial<K, const N: usize>(
    kernel: &K,
    (a, b): (&[L4; N], &[L4; N]),
    h: f64,
    p: [&[f64]; LANES],
    trig: &mut [SinCos; N],
    out: &mut LaneTrial<N>,
) where
    K: LaneKernel<N> + ?Sized,
{
    let mut c = [[0.0; LANES]; N];
    let mut v = [[0.0; LANES]; N];
    for i in 0..N {
        c[i] = lanes::zip(a[i], b[i], |x, y| 0.5 * (x + y));
        v[i] = lanes::zip(a[i], b[i], |x, y| (y - x) / h);
    }
    kernel.lagrangian_derivatives_lanes(&c, &v, p, trig, &mut out.d);
    let d = &out.d;
    (out.d1, out.d2) = first_blocks(d, h);
    for i in 0..N {
        for j in 0..N {
            for l in 0..LANES {
                out.d12[i][j][l] = second_blocks(d, h, i, j, l).1;
            }
        }
    }
}

/// `x = A⁻¹ y` of lane `l` (`transpose`: `A⁻ᵀ y`); `None` if singular.
#[inline]
fn lane_solve<const N: usize>(
    a: &[[L4; N]; N],
    y: &[f64; N],
    l: usize,
    transpose: bool,
) -> Option<[f64; N]> {
    let at = |i: usize, j: usize| if transpose { a[j][i][l] } else { a[i][j][l] };
    if N == 2 {
        let det = at(0, 0) * at(1, 1) - at(0, 1) * at(1, 0);
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let mut x = [0.0; N];
        x[0] = (at(1, 1) * y[0] - at(0, 1) * y[1]) / det;
        x[1] = (at(0, 0) * y[1] - at(1, 0) * y[0]) / det;
        return Some(x);
    }
    solve_small(
        std::array::from_fn(|i| std::array::from_fn(|j| at(i, j))),
        *y,
    )
}

/// How a lane's simulation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LaneOutcome {
    /// Converged in every step within the lane sweep.
    Done,
    /// Left the lane sweep (see the module docs): simulate this sample with the scalar
    /// integrator.
    Scalar,
}

#[inline]
fn amax<const N: usize>(x: &[f64; N]) -> f64 {
    x.iter().fold(0.0, |a: f64, v| a.max(v.abs()))
}

/// The predictor increment `g_k` of a path `P` (the increment of [`super::Guess::Follow`]):
/// `g_0 = P_1 − P_0`, `g_k = (P_{k+1} − P_k) − (P_k − P_{k−1})`.
#[inline]
pub(crate) fn path_increment<const N: usize>(path: &[[f64; N]], k: usize) -> [f64; N] {
    std::array::from_fn(|i| {
        if k == 0 {
            path[1][i] - path[0][i]
        } else {
            (path[k + 1][i] - path[k][i]) - (path[k][i] - path[k - 1][i])
        }
    })
}

/// The predictor increments `g_k` of [`simulate_lanes`] from every lane's path
/// ([`path_increment`]; the tests' guide).
#[cfg(test)]
fn path_increments<const N: usize>(paths: [&[[f64; N]]; LANES]) -> impl Fn(usize) -> [L4; N] + '_ {
    move |k| {
        let g = paths.map(|path| path_increment(path, k));
        std::array::from_fn(|i| std::array::from_fn(|l| g[l][i]))
    }
}

/// Simulate the lanes' samples: lane `l` from `x0 = (q0, q̇0)` under `u` with parameters
/// `params[l]` into `trajs[l]` (nodes, momenta, input map and statistics; the derivatives of
/// `L` at every step's midpoints go to `store`, all lanes together, for [`backward_lanes`]).
/// Step `k`'s predictor is `b = q_0 + g_0` (`k = 0`), `b = q_k + (q_k − q_{k−1}) + g_k` with
/// `guide(k)` the lanes' increments `g_k` (a path's second differences, see
/// [`path_increment`]). A lane that ends [`LaneOutcome::Scalar`] leaves its trajectory and
/// its part of `store` unspecified.
pub(crate) fn simulate_lanes<S: LagrangianSystem<N>, const N: usize>(
    integ: &VariationalIntegrator<'_, S, N>,
    (q0, qdot0): (&[f64; N], &[f64; N]),
    u: &[f64],
    params: [&[f64]; LANES],
    guide: impl Fn(usize) -> [L4; N],
    mut trajs: [&mut Trajectory<N>; LANES],
    store: &mut Vec<LagDerivLanes<N>>,
) -> [LaneOutcome; LANES] {
    let eps = f64::EPSILON;
    let h = integ.h;
    let m = integ.m;
    let k_int = trajs[0].intervals();
    let max_evals = integ.newton.max_iter + 1;
    let theta_max = integ.newton.max_contraction;
    let mut out = [LaneOutcome::Done; LANES];
    store.clear();
    let Some(kernel) = integ.sys.lanes() else {
        return [LaneOutcome::Scalar; LANES];
    };
    for l in 0..LANES {
        let t = &mut trajs[l];
        integ.sys.input_matrix(params[l], &mut t.b);
        t.q[0] = *q0;
        t.p[0] = mass_times(integ.sys, q0, qdot0, params[l]);
        t.stats = NewtonStats::default();
    }
    // every step overwrites both before reading them
    let (mut blk, mut blk_t) = (LaneTrial::zero(), LaneTrial::zero());
    for k in 0..k_int {
        let uk = &u[k * m..(k + 1) * m];
        let mut qk = [[0.0; LANES]; N];
        let mut b = [[0.0; LANES]; N];
        let mut f = [[0.0; N]; LANES];
        let mut pk = [[0.0; N]; LANES];
        let mut tol = [0.0; LANES];
        let mut pk_abs = [0.0; LANES];
        let mut f_abs = [0.0; LANES];
        for l in 0..LANES {
            let t = &trajs[l];
            f[l] = half_force::<N>(&t.b, uk, h).into();
            pk[l] = t.p[k];
            pk_abs[l] = amax(&pk[l]);
            tol[l] = integ.newton.tol * pk_abs[l].max(1.0);
            f_abs[l] = amax(&f[l]);
            for i in 0..N {
                qk[i][l] = t.q[k][i];
            }
        }
        let g = guide(k);
        for l in 0..LANES {
            let t = &trajs[l];
            for i in 0..N {
                b[i][l] = if k == 0 {
                    t.q[k][i] + g[i][l]
                } else {
                    t.q[k][i] + (t.q[k][i] - t.q[k - 1][i]) + g[i][l]
                };
            }
        }
        // afresh at every step's predictor, then from the previous trial: the angle
        // additions chain over one step's corrections only
        let mut trig = [SinCos::EMPTY; N];
        lane_trial(kernel, (&qk, &b), h, params, &mut trig, &mut blk);
        // per lane: R, the pending correction, evaluations, done
        let mut r = [[0.0; N]; LANES];
        let residual_of = |blk: &LaneTrial<N>, l: usize, r: &mut [f64; N]| {
            for i in 0..N {
                r[i] = pk[l][i] + blk.d1[i][l] + f[l][i];
            }
        };
        let floor_of = |blk: &LaneTrial<N>, l: usize| {
            let (mut lq, mut lv) = (0.0f64, 0.0f64);
            for i in 0..N {
                lq = lq.max((0.5 * (blk.d1[i][l] + blk.d2[i][l])).abs());
                lv = lv.max((0.5 * (blk.d2[i][l] - blk.d1[i][l])).abs());
            }
            16.0 * eps * (pk_abs[l] + lv + lq + f_abs[l])
        };
        for l in 0..LANES {
            residual_of(&blk, l, &mut r[l]);
        }
        let mut delta: [Option<[f64; N]>; LANES] = [None; LANES];
        let mut evals = [1usize; LANES];
        let mut active = out.map(|o| o == LaneOutcome::Done);
        let mut info = [(0usize, 0.0f64, 0.0f64, false); LANES];
        // per lane: |R| and the rounding floor at the accepted trial
        let mut res_floor = [(0.0f64, 0.0f64); LANES];
        loop {
            let mut step = [0.0; LANES];
            let mut scale_l = [0.0; LANES];
            let mut d = [[0.0; N]; LANES];
            for l in 0..LANES {
                if !active[l] {
                    continue;
                }
                let (residual, floor, dl) = match delta[l].take() {
                    // from an accepted trial: finite, not converged, its correction known
                    Some(x) => (res_floor[l].0, res_floor[l].1, x),
                    // at the predictor
                    None => {
                        let residual = amax(&r[l]);
                        if !residual.is_finite() {
                            (active[l], out[l]) = (false, LaneOutcome::Scalar);
                            continue;
                        }
                        let floor = floor_of(&blk, l);
                        if residual <= tol[l] || residual <= floor {
                            let at_floor = residual > tol[l];
                            (active[l], info[l]) = (false, (0, residual, floor, at_floor));
                            continue;
                        }
                        match lane_solve(&blk.d12, &r[l], l, false) {
                            Some(x) => (residual, floor, x),
                            None => {
                                (active[l], out[l]) = (false, LaneOutcome::Scalar);
                                continue;
                            }
                        }
                    }
                };
                let finish = |at_floor| (evals[l] - 1, residual, floor, at_floor);
                let s = amax(&dl);
                if !s.is_finite() {
                    (active[l], out[l]) = (false, LaneOutcome::Scalar);
                    continue;
                }
                let mut bl = [0.0; N];
                let mut dq = [0.0; N];
                for i in 0..N {
                    bl[i] = b[i][l];
                    dq[i] = b[i][l] - qk[i][l];
                }
                let sc = amax(&bl).max(amax(&dq));
                if s <= 4.0 * eps * sc {
                    (active[l], info[l]) = (false, finish(true));
                    continue;
                }
                if evals[l] >= max_evals {
                    (active[l], out[l]) = (false, LaneOutcome::Scalar);
                    continue;
                }
                (step[l], scale_l[l], d[l]) = (s, sc, dl);
            }
            if !active.iter().any(|a| *a) {
                break;
            }
            // the full step b − δ of every active lane
            let mut trial = b;
            for l in 0..LANES {
                if active[l] {
                    for i in 0..N {
                        trial[i][l] -= d[l][i];
                    }
                }
            }
            lane_trial(kernel, (&qk, &trial), h, params, &mut trig, &mut blk_t);
            for l in 0..LANES {
                if !active[l] {
                    continue;
                }
                evals[l] += 1;
                let mut r_t = [0.0; N];
                residual_of(&blk_t, l, &mut r_t);
                let res_t = amax(&r_t);
                let floor_t = floor_of(&blk_t, l);
                if res_t <= tol[l] || res_t <= floor_t {
                    // converged at the trial: done (what the next round's test would find)
                    for i in 0..N {
                        b[i][l] = trial[i][l];
                    }
                    blk.set_lane(l, &blk_t, l);
                    let at_floor = res_t > tol[l];
                    (active[l], info[l]) = (false, (evals[l] - 1, res_t, floor_t, at_floor));
                    continue;
                }
                let d_t = if res_t.is_finite() {
                    lane_solve(&blk_t.d12, &r_t, l, false).filter(|x| amax(x).is_finite())
                } else {
                    None
                };
                let accept = d_t.is_some_and(|x| {
                    let a = amax(&x);
                    a / step[l] <= theta_max || a <= 64.0 * eps * scale_l[l]
                });
                if !accept {
                    // would need damping: the scalar integrator takes this sample
                    (active[l], out[l]) = (false, LaneOutcome::Scalar);
                    continue;
                }
                for i in 0..N {
                    b[i][l] = trial[i][l];
                }
                blk.set_lane(l, &blk_t, l);
                res_floor[l] = (res_t, floor_t);
                delta[l] = d_t;
            }
        }
        for l in 0..LANES {
            if out[l] != LaneOutcome::Done {
                continue;
            }
            let t = &mut trajs[l];
            let (iterations, residual, floor, at_floor) = info[l];
            let st = &mut t.stats;
            st.iterations += iterations;
            st.max_iterations = st.max_iterations.max(iterations);
            st.max_residual = st.max_residual.max(residual);
            st.max_floor = st.max_floor.max(floor);
            st.floor_steps += at_floor as usize;
            t.q[k + 1] = std::array::from_fn(|i| b[i][l]);
            t.p[k + 1] = std::array::from_fn(|i| blk.d2[i][l] + f[l][i]);
        }
        store.push(blk.d);
        if out.iter().all(|o| *o == LaneOutcome::Scalar) {
            break;
        }
    }
    out
}

/// The adjoint sweep of every lane for `seeds.len()` seeds: seed `s` of lane `l` is
/// `(seeds[s].0[l], seeds[s].1[l])` (`∂Φ/∂q_K`, `∂Φ/∂p_K`), and its gradient `∂Φ/∂u` (`K × m`)
/// is written to `rows[(s·LANES + l)·nu ..][..nu]`. `store` holds the forward sweep's
/// derivatives of `L` ([`simulate_lanes`]; the slot blocks are formed here, once per step),
/// `trajs` the lanes' input maps. The lanes run together (every operation on [`L4`]); for
/// `N = 2`, `D₁₂⁻ᵀ` by the adjugate. Lanes not in `active` are computed but their rows are
/// not written.
/// `Err(l)`: the first active lane whose `D₁₂` is singular (its rows are unspecified).
pub(crate) fn backward_lanes<S: LagrangianSystem<N>, const N: usize>(
    integ: &VariationalIntegrator<'_, S, N>,
    trajs: [&Trajectory<N>; LANES],
    store: &[LagDerivLanes<N>],
    active: [bool; LANES],
    seeds: &[LaneSeed<N>],
    rows: &mut [f64],
) -> Result<(), usize> {
    let m = integ.m;
    let hh = 0.5 * integ.h;
    let k_int = store.len();
    let nu = k_int * m;
    let ns = seeds.len();
    debug_assert!(rows.len() >= ns * LANES * nu);
    debug_assert!(ns <= MAX_SEEDS);
    // λ_q, λ_p of every seed, lane-wise: [seed][i] is an L4
    let mut lq = [[[0.0; LANES]; N]; MAX_SEEDS];
    let mut lp = [[[0.0; LANES]; N]; MAX_SEEDS];
    for (s, (dq, dp)) in seeds.iter().enumerate() {
        for i in 0..N {
            lq[s][i] = std::array::from_fn(|l| dq[l][i]);
            lp[s][i] = std::array::from_fn(|l| dp[l][i]);
        }
    }
    // (h/2) B_ij of every lane
    let hb = |i: usize, j: usize| -> L4 { std::array::from_fn(|l| hh * trajs[l].b[i * m + j]) };
    for k in (0..k_int).rev() {
        let blk = &LaneBlocks::from_derivs(&store[k], integ.h);
        let a = &blk.d12;
        // D₁₂⁻ᵀ of every lane (N = 2: adj(D₁₂ᵀ)/det), once for all seeds
        let det = if N == 2 {
            let det = lanes::sub(lanes::mul(a[0][0], a[1][1]), lanes::mul(a[0][1], a[1][0]));
            if let Some(l) =
                (0..LANES).find(|&l| active[l] && !(det[l] != 0.0 && det[l].is_finite()))
            {
                return Err(l);
            }
            det
        } else {
            lanes::splat(1.0)
        };
        for s in 0..ns {
            // g = λ_q + D₂₂ᵀλ_p
            let mut g = lq[s];
            for i in 0..N {
                for j in 0..N {
                    g[i] = lanes::add(g[i], lanes::mul(blk.d22[j][i], lp[s][j]));
                }
            }
            // μ = D₁₂⁻ᵀ g
            let mut mu = [[0.0; LANES]; N];
            if N == 2 {
                // D₁₂ᵀ = [[a00, a10], [a01, a11]]
                mu[0] = lanes::zip(
                    lanes::sub(lanes::mul(a[1][1], g[0]), lanes::mul(a[1][0], g[1])),
                    det,
                    |x, d| x / d,
                );
                mu[1] = lanes::zip(
                    lanes::sub(lanes::mul(a[0][0], g[1]), lanes::mul(a[0][1], g[0])),
                    det,
                    |x, d| x / d,
                );
            } else {
                for l in 0..LANES {
                    let at: [[f64; N]; N] =
                        std::array::from_fn(|i| std::array::from_fn(|j| a[j][i][l]));
                    let gl: [f64; N] = std::array::from_fn(|i| g[i][l]);
                    match solve_small(at, gl) {
                        Some(x) => (0..N).for_each(|i| mu[i][l] = x[i]),
                        None if active[l] => return Err(l),
                        None => {}
                    }
                }
            }
            // ∂Φ/∂u_k = (h/2) Bᵀ(λ_p − μ)
            let mut diff = [[0.0; LANES]; N];
            for i in 0..N {
                diff[i] = lanes::sub(lp[s][i], mu[i]);
            }
            for j in 0..m {
                let mut acc = lanes::splat(0.0);
                for i in 0..N {
                    acc = lanes::add(acc, lanes::mul(hb(i, j), diff[i]));
                }
                for l in 0..LANES {
                    if active[l] {
                        rows[(s * LANES + l) * nu + k * m + j] = acc[l];
                    }
                }
            }
            // λ_q ← −D₁₁ᵀμ + D₂₁ᵀλ_p (D₂₁ = D₁₂ᵀ), λ_p ← −μ
            let mut q_new = [[0.0; LANES]; N];
            for i in 0..N {
                let mut v = lanes::splat(0.0);
                for j in 0..N {
                    v = lanes::sub(v, lanes::mul(blk.d11[j][i], mu[j]));
                    v = lanes::add(v, lanes::mul(blk.d12[i][j], lp[s][j]));
                }
                q_new[i] = v;
            }
            lq[s] = q_new;
            for i in 0..N {
                lp[s][i] = lanes::scale(-1.0, mu[i]);
            }
        }
    }
    Ok(())
}

/// One adjoint seed of every lane: `(∂Φ/∂q_K, ∂Φ/∂p_K)` by lane.
pub(crate) type LaneSeed<const N: usize> = ([[f64; N]; LANES], [[f64; N]; LANES]);

/// Most seeds of one [`backward_lanes`] call.
pub(crate) const MAX_SEEDS: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::NewtonSettings;
    use crate::mechanics::robot_arm::TwoLinkArm;
    use crate::vi::{Adjoint, Guess};

    fn setup() -> (TwoLinkArm, Vec<f64>, [Vec<f64>; LANES]) {
        let arm = TwoLinkArm::default();
        let k = 19;
        let u: Vec<f64> = (0..2 * k)
            .map(|i| 6.0 * ((i as f64) * 0.37).sin() + if i % 2 == 0 { 8.0 } else { -2.0 })
            .collect();
        let params = [
            vec![1.0, 1.0, 1.0, 1.0],
            vec![0.995, 1.004, 1.0, 1.0],
            vec![1.003, 0.996, 1.0, 1.0],
            vec![1.005, 1.005, 1.0, 1.0],
        ];
        (arm, u, params)
    }

    /// The tests' integrator (19 steps), initial state, and the trajectory of parameters `p`.
    fn nominal_run<'a>(
        arm: &'a TwoLinkArm,
        u: &[f64],
        p: &[f64],
    ) -> (
        VariationalIntegrator<'a, TwoLinkArm, 2>,
        ([f64; 2], [f64; 2]),
        Trajectory<2>,
    ) {
        let integ = VariationalIntegrator::new(arm, 1.0 / 19.0, NewtonSettings::default());
        let (q0, qd0) = ([-1.5, -1.6], [0.0, 0.0]);
        let mut nominal = Trajectory::new(19, 2);
        integ.simulate(&q0, &qd0, u, p, &mut nominal).unwrap();
        (integ, (q0, qd0), nominal)
    }

    /// [`simulate_lanes`] of the four samples `params` into new trajectories and block store.
    fn run_lanes(
        integ: &VariationalIntegrator<'_, TwoLinkArm, 2>,
        x0: (&[f64; 2], &[f64; 2]),
        u: &[f64],
        params: &[Vec<f64>; LANES],
        paths: [&[[f64; 2]]; LANES],
    ) -> (
        [LaneOutcome; LANES],
        [Trajectory<2>; LANES],
        Vec<LagDerivLanes<2>>,
    ) {
        let mut trajs: [Trajectory<2>; LANES] = std::array::from_fn(|_| Trajectory::new(19, 2));
        let p = std::array::from_fn(|l| params[l].as_slice());
        let mut store = Vec::new();
        let guide = path_increments(paths);
        let out = simulate_lanes(integ, x0, u, p, guide, trajs.each_mut(), &mut store);
        (out, trajs, store)
    }

    /// Lanes end where scalar runs of the same samples end (within the Newton tolerance), and
    /// their adjoint rows are the scalar adjoint's.
    #[test]
    fn lanes_match_scalar_simulations_and_adjoints() {
        let (arm, u, params) = setup();
        let (integ, (q0, qd0), nominal) = nominal_run(&arm, &u, &params[0]);
        let paths = [nominal.q.as_slice(); LANES];
        let (out, trajs, store) = run_lanes(&integ, (&q0, &qd0), &u, &params, paths);
        assert_eq!(out, [LaneOutcome::Done; LANES]);
        let mut rows = vec![0.0; 2 * LANES * 38];
        let mut seeds = [([[0.0; 2]; LANES], [[0.0; 2]; LANES]); 2];
        for l in 0..LANES {
            seeds[0].0[l] = [1.0, 0.5];
            seeds[1].1[l] = [-0.3, 2.0];
        }
        let tr = std::array::from_fn(|l| &trajs[l]);
        backward_lanes(&integ, tr, &store, [true; LANES], &seeds, &mut rows).unwrap();
        for l in 0..LANES {
            let mut scalar = Trajectory::new(19, 2);
            integ
                .simulate_with(
                    &q0,
                    &qd0,
                    &u,
                    &params[l],
                    &mut scalar,
                    Guess::Follow(&nominal.q),
                )
                .unwrap();
            for k in 0..=19 {
                for i in 0..2 {
                    let (a, b) = (trajs[l].q[k][i], scalar.q[k][i]);
                    assert!((a - b).abs() < 1e-11, "lane {l} node {k}: {a} vs {b}");
                }
            }
            for (s, seed) in seeds.iter().enumerate() {
                let mut g = vec![0.0; 38];
                Adjoint::backward(&integ, &scalar, &seed.0[l], &seed.1[l], 1.0, &mut g).unwrap();
                let row = &rows[(s * LANES + l) * 38..(s * LANES + l + 1) * 38];
                let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                for (a, b) in row.iter().zip(&g) {
                    assert!((a - b).abs() < 1e-9 * gmax, "lane {l} seed {s}: {a} vs {b}");
                }
            }
        }
    }

    /// A sample's lane trajectory is bitwise the same whichever samples share its chunk and
    /// in which lane it runs (the angle-addition `sin`/`cos` keep per-lane state).
    #[test]
    fn a_lanes_numbers_do_not_depend_on_its_neighbours() {
        let (arm, u, params) = setup();
        let (integ, (q0, qd0), nominal) = nominal_run(&arm, &u, &params[0]);
        let paths = [nominal.q.as_slice(); LANES];
        let (_, alone, _) = run_lanes(&integ, (&q0, &qd0), &u, &params, paths);
        // sample 3 in lane 0 beside other samples (which take other numbers of corrections)
        let others = [
            params[3].clone(),
            vec![0.995, 0.995, 1.0, 1.0],
            vec![1.001, 1.0, 1.0, 1.0],
            vec![1.0, 1.0, 1.0, 1.0],
        ];
        let (out, moved, _) = run_lanes(&integ, (&q0, &qd0), &u, &others, paths);
        assert_eq!(out, [LaneOutcome::Done; LANES]);
        assert_eq!(moved[0].q, alone[3].q);
        assert_eq!(moved[0].p, alone[3].p);
        assert_eq!(moved[3].q, alone[0].q);
    }

    /// A lane whose Newton step would need damping leaves the sweep for the scalar
    /// integrator; the others are not affected.
    #[test]
    fn a_lane_that_needs_damping_is_handed_to_the_scalar_integrator() {
        let (arm, u, params) = setup();
        let (integ, (q0, qd0), nominal) = nominal_run(&arm, &u, &params[0]);
        // a far-off predictor for lane 2
        let mut bad = nominal.q.clone();
        for (k, q) in bad.iter_mut().enumerate() {
            q[0] += 3.0 * (k as f64);
        }
        let mut paths = [nominal.q.as_slice(); LANES];
        paths[2] = &bad;
        let (out, trajs, _) = run_lanes(&integ, (&q0, &qd0), &u, &params, paths);
        assert_eq!(out[2], LaneOutcome::Scalar);
        for l in [0, 1, 3] {
            assert_eq!(out[l], LaneOutcome::Done);
            let mut scalar = Trajectory::new(19, 2);
            integ
                .simulate_with(
                    &q0,
                    &qd0,
                    &u,
                    &params[l],
                    &mut scalar,
                    Guess::Follow(&nominal.q),
                )
                .unwrap();
            assert!((trajs[l].q[19][0] - scalar.q[19][0]).abs() < 1e-11);
        }
    }
}
