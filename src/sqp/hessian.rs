//! Making the QP Hessian positive definite, and its Cholesky factor.
//!
//! The dual QP method needs `H ≻ 0`. With the exact Hessian `W = ∇²ₓₓL(x, λ)` the solver
//! tries, in this order, and takes the first matrix whose Cholesky factorization succeeds
//! with pivots `L_jj² > δ·s` (`s = max(1, maxᵢ|Wᵢᵢ|)`, `δ = 1e-10`):
//!
//! 1. `H = W` itself;
//! 2. `H = W + ρ·A_𝒜A_𝒜ᵀ` for `ρ = ρ₀, 10²ρ₀, …, 10¹⁰ρ₀` (`ρ₀ = s / maxᵢ‖aᵢ‖²`), where the
//!    columns of `A_𝒜` are the gradients of the constraints and bounds expected active (the
//!    equalities and the final working set of the previous QP). On the QP's feasible set with
//!    these constraints active, `aᵢᵀd` is fixed, so `½ρ‖A_𝒜ᵀd‖²` is constant and the QP
//!    solution is unchanged while the active set stays the same: this convexifies `W` only
//!    off the null space of the active constraints, which keeps the fast local convergence of
//!    the exact Hessian when `W` is positive definite on that null space (second-order
//!    sufficient conditions) but indefinite in the full space;
//! 3. `H = W + ρ·A_𝒜A_𝒜ᵀ + τI` (ρ capped at `1e10·τ / maxᵢ(A_𝒜A_𝒜ᵀ)ᵢᵢ` for conditioning):
//!    when `W` is indefinite on the null space itself, the identity shift then only has to
//!    fix that null space, not the full space (DMOC: τ ≈ 0.45 instead of 1840). The QP
//!    multipliers of the expected-active constraints are corrected by `λᵢ += ρ·aᵢᵀd`;
//! 4. `H = W + τI` (and always in the elastic QP, whose constraints are relaxed) with the smallest `τ` of `τ₀, 4τ₀, 16τ₀, …` that works, where `τ₀ =
//!    max(τ_min·s, τ_prev/4)` reuses the shift of the previous iteration (`τ_min = 1e-8`),
//!    so `τ` ends within a factor 4 of the smallest workable shift:
//!    the classical modified-Newton regularization (Nocedal & Wright, Alg. 3.3), which
//!    convexifies in the full space and therefore slows the local convergence to linear
//!    where it is needed near a solution.
//!
//! A BFGS matrix is positive definite by construction and factors in step 1.
//!
//! **Damping.** After a short line-search step (`α < 0.1`) the driver imposes a floor on the
//! identity shift for the next iteration, `τ ≥ max(10·τ_used, 10⁻⁴·s)`, skipping steps 1–2;
//! after full steps the floor decays by 4 per iteration and vanishes below `10⁻⁸·s`
//! (Levenberg–Marquardt-style control of the step length when the quadratic model is poor
//! far from the solution, e.g. along a curved constraint; exact Hessian only).
//!
//! **Time limit.** Every factorization checks a deadline once per column (`O(n·j)` work
//! each) and ends with [`FactorFailure::TimeLimit`] past it: a dense `n = 5000` factor costs
//! tens of seconds, so the SQP's `max_time_s` must reach inside it.

use std::time::Instant;

use nalgebra::DMatrix;

/// Relative pivot threshold of the factorization.
const PIVOT_REL: f64 = 1e-10;
/// Smallest identity shift, relative to `s`.
const TAU_MIN: f64 = 1e-8;
/// Growth factor of the identity shift between attempts.
const TAU_GROWTH: f64 = 4.0;
/// Number of augmentation factors `ρ` tried.
const RHO_STEPS: usize = 6;
/// Largest `ρ·max(A_𝒜A_𝒜ᵀ)ᵢᵢ/τ` of the combined shift.
const COND_MAX: f64 = 1e10;
/// Growth factor of `ρ` between attempts.
const RHO_GROWTH: f64 = 1e2;

/// Why a factorization gave no factor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FactorFailure {
    /// No shift made the matrix positive definite (a non-finite matrix).
    NotPositiveDefinite,
    /// The deadline passed during the factorization.
    TimeLimit,
}

/// In-place Cholesky of the symmetric `a` (lower triangle read and overwritten by `L`, upper
/// triangle zeroed). [`FactorFailure::NotPositiveDefinite`] when a pivot falls below
/// `min_pivot`, [`FactorFailure::TimeLimit`] when `deadline` passes (checked per column).
/// Left-looking and column oriented (contiguous in nalgebra's column-major storage).
pub fn cholesky_in_place(
    a: &mut DMatrix<f64>,
    min_pivot: f64,
    deadline: Option<Instant>,
) -> Result<(), FactorFailure> {
    let n = a.nrows();
    let buf = a.as_mut_slice();
    for j in 0..n {
        if deadline.is_some_and(|t| Instant::now() > t) {
            return Err(FactorFailure::TimeLimit);
        }
        let (left, right) = buf.split_at_mut(j * n);
        let colj = &mut right[..n];
        for k in 0..j {
            let colk = &left[k * n..(k + 1) * n];
            let ljk = colk[j];
            if ljk != 0.0 {
                for i in j..n {
                    colj[i] -= ljk * colk[i];
                }
            }
        }
        let djj = colj[j];
        if djj.is_nan() || djj <= min_pivot {
            return Err(FactorFailure::NotPositiveDefinite);
        }
        let ljj = djj.sqrt();
        colj[j] = ljj;
        for v in &mut colj[j + 1..] {
            *v /= ljj;
        }
        colj[..j].fill(0.0);
    }
    Ok(())
}

/// Writes `A_𝒜A_𝒜ᵀ` into its argument; `false` when no constraint is expected active.
pub type BuildAat<'a> = &'a mut dyn FnMut(&mut DMatrix<f64>) -> bool;

/// Which modification made the Hessian positive definite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shift {
    /// None needed.
    None,
    /// `W + ρ·A_𝒜A_𝒜ᵀ`.
    Augmented(f64),
    /// `W + τI`.
    Identity(f64),
    /// `W + ρ·A_𝒜A_𝒜ᵀ + τI` (`ρ`, `τ`).
    AugmentedIdentity(f64, f64),
}

impl Shift {
    /// The augmentation `ρ` of `A_𝒜A_𝒜ᵀ` (0 for none).
    pub fn rho(&self) -> f64 {
        match *self {
            Shift::Augmented(r) | Shift::AugmentedIdentity(r, _) => r,
            _ => 0.0,
        }
    }

    /// The identity shift `τ` (0 for none).
    pub fn tau(&self) -> f64 {
        match *self {
            Shift::Identity(t) | Shift::AugmentedIdentity(_, t) => t,
            _ => 0.0,
        }
    }
}

/// Remembers the last shift between iterations.
#[derive(Debug, Clone, Default)]
pub struct Regularization {
    /// Identity shift used in the last factorization that needed one.
    pub last_tau: f64,
    /// Minimum identity shift imposed by the driver (Levenberg–Marquardt-style damping
    /// after short line-search steps); `0` for none.
    pub damping: f64,
}

impl Regularization {
    /// Factor `h` (modified as in the module docs) into `factor` (lower Cholesky factor);
    /// `build_aat` writes `A_𝒜A_𝒜ᵀ` into `aat` and is only called when `h` itself is not
    /// positive definite (it returns `false` when there is no active constraint).
    /// [`FactorFailure::NotPositiveDefinite`] when even `τ = 1e20·s` fails (a non-finite
    /// matrix), [`FactorFailure::TimeLimit`] when `deadline` passes.
    pub fn factor(
        &mut self,
        h: &DMatrix<f64>,
        build_aat: Option<BuildAat<'_>>,
        aat: &mut DMatrix<f64>,
        factor: &mut DMatrix<f64>,
        deadline: Option<Instant>,
    ) -> Result<Shift, FactorFailure> {
        let n = h.nrows();
        let s = (0..n).map(|i| h[(i, i)].abs()).fold(1.0, f64::max);
        let min_pivot = PIVOT_REL * s;
        if self.damping > 0.0 {
            return self.identity_shift(h, None, factor, s, self.damping, deadline);
        }
        factor.copy_from(h);
        if attempt(factor, min_pivot, deadline)? {
            return Ok(Shift::None);
        }
        let mut rho_max = 0.0;
        if let Some(build) = build_aat {
            let amax = if build(aat) {
                (0..n).map(|i| aat[(i, i)]).fold(0.0, f64::max)
            } else {
                0.0
            };
            if amax > 0.0 {
                let mut rho = s / amax;
                for _ in 0..RHO_STEPS {
                    factor.copy_from(h);
                    factor.zip_apply(aat, |f, a| *f += rho * a);
                    if attempt(factor, min_pivot, deadline)? {
                        return Ok(Shift::Augmented(rho));
                    }
                    rho_max = rho;
                    rho *= RHO_GROWTH;
                }
            }
        }
        if rho_max > 0.0 {
            // W is indefinite on the null space of A_𝒜: shift only as much as that needs,
            // keeping the augmentation off it (monotone in ρ, so the largest ρ suffices)
            return self.identity_shift(h, Some((aat, rho_max)), factor, s, 0.0, deadline);
        }
        self.identity_shift(h, None, factor, s, 0.0, deadline)
    }

    /// `h + τI` with the smallest workable `τ ≥ floor` of the sequence in the module docs.
    fn identity_shift(
        &mut self,
        h: &DMatrix<f64>,
        aug: Option<(&DMatrix<f64>, f64)>,
        factor: &mut DMatrix<f64>,
        s: f64,
        floor: f64,
        deadline: Option<Instant>,
    ) -> Result<Shift, FactorFailure> {
        let n = h.nrows();
        let min_pivot = PIVOT_REL * s;
        let mut tau = (TAU_MIN * s).max(self.last_tau / 4.0).max(floor);
        loop {
            factor.copy_from(h);
            let rho = aug.map_or(0.0, |(aat, rho_max)| {
                // ρ·max(A_𝒜A_𝒜ᵀ)ᵢᵢ / τ ≤ 1e10 bounds the condition of the shifted matrix
                let amax = (0..n).map(|i| aat[(i, i)]).fold(0.0, f64::max);
                let r = rho_max.min(COND_MAX * tau / amax);
                factor.zip_apply(aat, |f, a| *f += r * a);
                r
            });
            for i in 0..n {
                factor[(i, i)] += tau;
            }
            if attempt(factor, min_pivot, deadline)? {
                self.last_tau = tau;
                return Ok(match aug {
                    Some(_) => Shift::AugmentedIdentity(rho, tau),
                    None => Shift::Identity(tau),
                });
            }
            if tau > 1e20 * s {
                return Err(FactorFailure::NotPositiveDefinite);
            }
            tau *= TAU_GROWTH;
        }
    }
}

/// One factorization attempt: `Ok(true)` factored, `Ok(false)` not positive definite (try
/// the next modification), `Err` past the deadline.
fn attempt(
    factor: &mut DMatrix<f64>,
    min_pivot: f64,
    deadline: Option<Instant>,
) -> Result<bool, FactorFailure> {
    match cholesky_in_place(factor, min_pivot, deadline) {
        Ok(()) => Ok(true),
        Err(FactorFailure::NotPositiveDefinite) => Ok(false),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_matches_nalgebra() {
        let m = DMatrix::from_fn(6, 6, |i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
        let a = m.transpose() * &m + DMatrix::identity(6, 6);
        let mut l = a.clone();
        assert!(cholesky_in_place(&mut l, 1e-12, None).is_ok());
        let reference = a.clone().cholesky().unwrap().l();
        assert!((l - reference).norm() < 1e-12);
    }

    #[test]
    fn factorization_stops_at_the_deadline() {
        let h = DMatrix::from_fn(40, 40, |i, j| if i == j { 2.0 } else { 0.01 });
        let past = Some(Instant::now() - std::time::Duration::from_millis(1));
        let mut l = h.clone();
        assert_eq!(
            cholesky_in_place(&mut l, 1e-12, past),
            Err(FactorFailure::TimeLimit)
        );
        let mut f = DMatrix::zeros(40, 40);
        let mut reg = Regularization {
            damping: 1e-3,
            ..Default::default()
        };
        let r = reg.factor(&h, None, &mut DMatrix::zeros(40, 40), &mut f, past);
        assert_eq!(r, Err(FactorFailure::TimeLimit));
        // a far deadline changes nothing
        let far = Some(Instant::now() + std::time::Duration::from_secs(3600));
        let (mut l1, mut l2) = (h.clone(), h.clone());
        assert!(cholesky_in_place(&mut l1, 1e-12, None).is_ok());
        assert!(cholesky_in_place(&mut l2, 1e-12, far).is_ok());
        assert_eq!(l1, l2);
    }

    #[test]
    fn pd_matrix_is_factored_without_shift() {
        let h = DMatrix::from_row_slice(2, 2, &[4.0, 2.0, 2.0, 3.0]);
        let mut f = DMatrix::zeros(2, 2);
        let shift = Regularization::default()
            .factor(&h, None, &mut DMatrix::zeros(2, 2), &mut f, None)
            .unwrap();
        assert_eq!(shift, Shift::None);
        let back = &f * f.transpose();
        assert!((back - h).norm() < 1e-14);
    }

    #[test]
    fn indefinite_matrix_gets_a_shift() {
        let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
        let mut f = DMatrix::zeros(2, 2);
        let Ok(Shift::Identity(tau)) =
            Regularization::default().factor(&h, None, &mut DMatrix::zeros(2, 2), &mut f, None)
        else {
            panic!("expected an identity shift")
        };
        assert!(tau > 2.0 && tau < 8.0 + 1e-6, "{tau}");
        let back = &f * f.transpose();
        let shifted = &h + DMatrix::identity(2, 2) * tau;
        assert!((back - shifted).norm() < 1e-12);
    }

    #[test]
    fn indefinite_off_the_active_null_space_uses_the_augmented_shift() {
        // W = diag(1, −2) is positive on the null space of the active a = e₂.
        let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
        let aat = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        let mut build = |m: &mut DMatrix<f64>| {
            m.copy_from(&aat);
            true
        };
        let mut f = DMatrix::zeros(2, 2);
        let mut buf = DMatrix::zeros(2, 2);
        let shift = Regularization::default()
            .factor(&h, Some(&mut build), &mut buf, &mut f, None)
            .unwrap();
        let Shift::Augmented(rho) = shift else {
            panic!("{shift:?}")
        };
        let back = &f * f.transpose();
        assert!((back - (&h + &aat * rho)).norm() < 1e-12);
        // … but not when W is indefinite on that null space: then the identity shift only
        // has to fix the null space (τ ≈ 1 here, not the full-space eigenvalue)
        let h = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -100.0]);
        let shift = Regularization::default()
            .factor(&h, Some(&mut build), &mut buf, &mut f, None)
            .unwrap();
        let Shift::AugmentedIdentity(rho, tau) = shift else {
            panic!("{shift:?}")
        };
        assert!(tau > 1.0 && tau < 4.0 + 1e-6, "{tau}");
        let back = &f * f.transpose();
        let shifted = &h + &aat * rho + DMatrix::identity(2, 2) * tau;
        assert!((back - &shifted).norm() < 1e-9 * shifted.norm());
    }
}
