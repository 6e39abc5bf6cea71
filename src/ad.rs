//! Forward-mode automatic differentiation with nestable dual numbers.
//!
//! A dual number `a + b ε` with `ε² = 0` carries a value and one directional derivative:
//! `f(a + b ε) = f(a) + f'(a) b ε`. [`Dual<T>`] is generic over its component type, so duals
//! nest: `Dual<Dual<f64>>` seeded with directions `eᵢ` (outer) and `eⱼ` (inner) yields
//! `∂²f/∂xᵢ∂xⱼ` in its `eps.eps` part, and `Dual<Dual<Dual<f64>>>` a third derivative.
//! Code written once against the [`Real`] trait (a mass matrix, a potential, an objective)
//! is evaluated with `f64` for values and with duals for exact derivatives.
//!
//! [`DualBlock<N, M>`] carries `M·N` directional derivatives at once (`f(a + Σ bᵣ εᵣ) = f(a) +
//! f'(a) Σ bᵣ εᵣ`, `εᵣεₛ = 0`): one pass gives a whole Jacobian block, with every elementary
//! function evaluated once instead of once per direction; each derivative takes exactly the
//! operations of a [`Dual<f64>`] seeded in its direction.
//!
//! All types are `Copy` and allocation-free.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar: `f64` or a (nested) dual number over `f64`.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + PartialOrd
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// A constant (all derivative parts zero).
    fn cst(v: f64) -> Self;
    /// The `f64` value at the bottom of the nesting.
    fn value(&self) -> f64;
    /// `sin x` (x in rad).
    fn sin(self) -> Self;
    /// `cos x` (x in rad).
    fn cos(self) -> Self;
    /// `tan x` (x in rad).
    fn tan(self) -> Self;
    /// `eˣ`.
    fn exp(self) -> Self;
    /// The natural logarithm `ln x` (NaN for `x < 0`, as for `f64`).
    fn ln(self) -> Self;
    /// `√x` (the derivative `1/(2√x)` is infinite at 0).
    fn sqrt(self) -> Self;
    /// `xⁿ` for an integer exponent (`x⁰ = 1` with zero derivative).
    fn powi(self, n: i32) -> Self;
    /// `self^p` for a constant exponent.
    fn powf(self, p: f64) -> Self;
    /// `arctan x` (rad).
    fn atan(self) -> Self;
    /// `arcsin x` (rad; the derivative is infinite at `|x| = 1`).
    fn asin(self) -> Self;
    /// `arccos x` (rad; the derivative is infinite at `|x| = 1`).
    fn acos(self) -> Self;
    /// `sinh x`.
    fn sinh(self) -> Self;
    /// `cosh x`.
    fn cosh(self) -> Self;
    /// `tanh x`.
    fn tanh(self) -> Self;
    /// `(sin x, cos x)` together (one call for `f64`).
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// `|x|` (derivative `sign(x)`, 0 at 0).
    fn abs(self) -> Self {
        if self.value() < 0.0 {
            -self
        } else {
            self
        }
    }
    /// `self^y` for a variable exponent (`exp(y ln self)`).
    fn pow(self, y: Self) -> Self {
        (self.ln() * y).exp()
    }
    /// The constant 0.
    fn zero() -> Self {
        Self::cst(0.0)
    }
    /// The constant 1.
    fn one() -> Self {
        Self::cst(1.0)
    }
}

impl Real for f64 {
    fn cst(v: f64) -> Self {
        v
    }
    fn value(&self) -> f64 {
        *self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn tan(self) -> Self {
        f64::tan(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    fn powf(self, p: f64) -> Self {
        f64::powf(self, p)
    }
    fn atan(self) -> Self {
        f64::atan(self)
    }
    fn asin(self) -> Self {
        f64::asin(self)
    }
    fn acos(self) -> Self {
        f64::acos(self)
    }
    fn sinh(self) -> Self {
        f64::sinh(self)
    }
    fn cosh(self) -> Self {
        f64::cosh(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
}

/// `re + eps·ε` with `ε² = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Dual<T> {
    /// The value `a` of `a + b ε`.
    pub re: T,
    /// The directional derivative `b` of `a + b ε`.
    pub eps: T,
}

/// Second-order (hyper-dual) number: `Dual<Dual<f64>>`.
pub type Dual2 = Dual<Dual<f64>>;
/// Third-order nesting.
pub type Dual3 = Dual<Dual2>;

impl<T: Real> Dual<T> {
    /// `re + eps·ε`.
    pub fn new(re: T, eps: T) -> Self {
        Dual { re, eps }
    }
    /// A variable seeded with derivative `1` in this direction.
    pub fn var(re: T) -> Self {
        Dual { re, eps: T::one() }
    }
    /// Chain rule: `f(re) + f'(re)·eps ε`.
    #[inline]
    fn chain(self, f: T, df: T) -> Self {
        Dual {
            re: f,
            eps: df * self.eps,
        }
    }
}

impl Dual2 {
    /// Seed `x` with outer direction `a` and inner direction `b` (each 0 or 1).
    pub fn seed(x: f64, a: f64, b: f64) -> Self {
        Dual {
            re: Dual { re: x, eps: b },
            eps: Dual { re: a, eps: 0.0 },
        }
    }
    /// `(value, d/da, d/db, d²/dadb)`.
    pub fn parts(&self) -> (f64, f64, f64, f64) {
        (self.re.re, self.eps.re, self.re.eps, self.eps.eps)
    }
}

impl<T: Real> PartialOrd for Dual<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&other.re)
    }
}

impl<T: Real> Add for Dual<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Dual::new(self.re + o.re, self.eps + o.eps)
    }
}
impl<T: Real> Sub for Dual<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Dual::new(self.re - o.re, self.eps - o.eps)
    }
}
impl<T: Real> Mul for Dual<T> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        Dual::new(self.re * o.re, self.re * o.eps + self.eps * o.re)
    }
}
impl<T: Real> Div for Dual<T> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let inv = T::one() / o.re;
        let re = self.re * inv;
        Dual::new(re, (self.eps - re * o.eps) * inv)
    }
}
impl<T: Real> Neg for Dual<T> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Dual::new(-self.re, -self.eps)
    }
}
impl<T: Real> Add<f64> for Dual<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: f64) -> Self {
        Dual::new(self.re + o, self.eps)
    }
}
impl<T: Real> Sub<f64> for Dual<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: f64) -> Self {
        Dual::new(self.re - o, self.eps)
    }
}
impl<T: Real> Mul<f64> for Dual<T> {
    type Output = Self;
    #[inline]
    fn mul(self, o: f64) -> Self {
        Dual::new(self.re * o, self.eps * o)
    }
}
impl<T: Real> Div<f64> for Dual<T> {
    type Output = Self;
    #[inline]
    fn div(self, o: f64) -> Self {
        Dual::new(self.re / o, self.eps / o)
    }
}
impl<T: Real> Add<Dual<T>> for f64 {
    type Output = Dual<T>;
    fn add(self, o: Dual<T>) -> Dual<T> {
        o + self
    }
}
impl<T: Real> Sub<Dual<T>> for f64 {
    type Output = Dual<T>;
    fn sub(self, o: Dual<T>) -> Dual<T> {
        -o + self
    }
}
impl<T: Real> Mul<Dual<T>> for f64 {
    type Output = Dual<T>;
    fn mul(self, o: Dual<T>) -> Dual<T> {
        o * self
    }
}
impl<T: Real> Div<Dual<T>> for f64 {
    type Output = Dual<T>;
    fn div(self, o: Dual<T>) -> Dual<T> {
        Dual::cst(self) / o
    }
}

/// `a ∘= b` as `a = a ∘ b` for the four operators of a dual type (`[generics] Type`).
macro_rules! assign_ops {
    ([$($g:tt)*] $ty:ty) => {
        assign_ops!(@one [$($g)*] $ty, AddAssign add_assign +);
        assign_ops!(@one [$($g)*] $ty, SubAssign sub_assign -);
        assign_ops!(@one [$($g)*] $ty, MulAssign mul_assign *);
        assign_ops!(@one [$($g)*] $ty, DivAssign div_assign /);
    };
    (@one [$($g:tt)*] $ty:ty, $tr:ident $m:ident $op:tt) => {
        impl<$($g)*> $tr for $ty {
            #[inline]
            fn $m(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}
assign_ops!([T: Real] Dual<T>);

/// The chain rules of the elementary functions in an `impl Real` of a dual type with a
/// value `re: $re` and `chain(f(re), f'(re))` ([`Dual`], [`DualBlock`]).
macro_rules! elementary_chain_rules {
    ($re:ty) => {
        fn sin(self) -> Self {
            self.chain(self.re.sin(), self.re.cos())
        }
        fn sin_cos(self) -> (Self, Self) {
            let (s, c) = self.re.sin_cos();
            (self.chain(s, c), self.chain(c, -s))
        }
        fn cos(self) -> Self {
            self.chain(self.re.cos(), -self.re.sin())
        }
        fn tan(self) -> Self {
            let t = self.re.tan();
            self.chain(t, t * t + 1.0)
        }
        fn exp(self) -> Self {
            let e = self.re.exp();
            self.chain(e, e)
        }
        fn ln(self) -> Self {
            self.chain(self.re.ln(), <$re as Real>::one() / self.re)
        }
        fn sqrt(self) -> Self {
            let s = self.re.sqrt();
            self.chain(s, <$re as Real>::one() / (s * 2.0))
        }
        fn powi(self, n: i32) -> Self {
            if n == 0 {
                return Self::one();
            }
            self.chain(self.re.powi(n), self.re.powi(n - 1) * n as f64)
        }
        fn powf(self, p: f64) -> Self {
            self.chain(self.re.powf(p), self.re.powf(p - 1.0) * p)
        }
        fn atan(self) -> Self {
            self.chain(
                self.re.atan(),
                <$re as Real>::one() / (self.re * self.re + 1.0),
            )
        }
        fn asin(self) -> Self {
            let d = <$re as Real>::one() / (-(self.re * self.re) + 1.0).sqrt();
            self.chain(self.re.asin(), d)
        }
        fn acos(self) -> Self {
            let d = -(<$re as Real>::one() / (-(self.re * self.re) + 1.0).sqrt());
            self.chain(self.re.acos(), d)
        }
        fn sinh(self) -> Self {
            self.chain(self.re.sinh(), self.re.cosh())
        }
        fn cosh(self) -> Self {
            self.chain(self.re.cosh(), self.re.sinh())
        }
        fn tanh(self) -> Self {
            let t = self.re.tanh();
            self.chain(t, -(t * t) + 1.0)
        }
    };
}

impl<T: Real> Real for Dual<T> {
    fn cst(v: f64) -> Self {
        Dual::new(T::cst(v), T::zero())
    }
    fn value(&self) -> f64 {
        self.re.value()
    }
    elementary_chain_rules!(T);
}

/// A value with an `M × N` block of directional derivatives: `re + Σᵢⱼ eps[i][j] εᵢⱼ` with all
/// products `εε = 0` (vector-mode forward differentiation, e.g. `M = 2` blocks of `N`
/// directions: `∂/∂q` and `∂/∂p` of a terminal residual in one pass).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DualBlock<const N: usize, const M: usize> {
    /// The value.
    pub re: f64,
    /// The directional derivatives, `eps[i][j]` in direction `(block i, entry j)`.
    pub eps: [[f64; N]; M],
}

impl<const N: usize, const M: usize> DualBlock<N, M> {
    /// `re` seeded with derivative 1 in direction `(block, i)` and 0 in the others.
    pub fn var(re: f64, block: usize, i: usize) -> Self {
        let mut x = Self::cst(re);
        x.eps[block][i] = 1.0;
        x
    }
    #[inline]
    fn map_eps(self, f: impl Fn(f64) -> f64) -> [[f64; N]; M] {
        self.eps.map(|row| row.map(&f))
    }
    #[inline]
    fn zip_eps(self, o: Self, f: impl Fn(f64, f64) -> f64) -> [[f64; N]; M] {
        std::array::from_fn(|i| std::array::from_fn(|j| f(self.eps[i][j], o.eps[i][j])))
    }
    /// Chain rule: `f(re) + f'(re)·eps`.
    #[inline]
    fn chain(self, f: f64, df: f64) -> Self {
        DualBlock {
            re: f,
            eps: self.map_eps(|e| df * e),
        }
    }
}

impl<const N: usize, const M: usize> PartialOrd for DualBlock<N, M> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&other.re)
    }
}

impl<const N: usize, const M: usize> Add for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        DualBlock {
            re: self.re + o.re,
            eps: self.zip_eps(o, |a, b| a + b),
        }
    }
}
impl<const N: usize, const M: usize> Sub for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        DualBlock {
            re: self.re - o.re,
            eps: self.zip_eps(o, |a, b| a - b),
        }
    }
}
impl<const N: usize, const M: usize> Mul for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    #[allow(clippy::suspicious_arithmetic_impl)] // the product rule
    fn mul(self, o: Self) -> Self {
        DualBlock {
            re: self.re * o.re,
            eps: self.zip_eps(o, |a, b| self.re * b + a * o.re),
        }
    }
}
impl<const N: usize, const M: usize> Div for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let re = self.re * inv;
        DualBlock {
            re,
            eps: self.zip_eps(o, |a, b| (a - re * b) * inv),
        }
    }
}
impl<const N: usize, const M: usize> Neg for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        DualBlock {
            re: -self.re,
            eps: self.map_eps(|e| -e),
        }
    }
}
impl<const N: usize, const M: usize> Add<f64> for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn add(self, o: f64) -> Self {
        DualBlock {
            re: self.re + o,
            eps: self.eps,
        }
    }
}
impl<const N: usize, const M: usize> Sub<f64> for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn sub(self, o: f64) -> Self {
        DualBlock {
            re: self.re - o,
            eps: self.eps,
        }
    }
}
impl<const N: usize, const M: usize> Mul<f64> for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn mul(self, o: f64) -> Self {
        DualBlock {
            re: self.re * o,
            eps: self.map_eps(|e| e * o),
        }
    }
}
impl<const N: usize, const M: usize> Div<f64> for DualBlock<N, M> {
    type Output = Self;
    #[inline]
    fn div(self, o: f64) -> Self {
        DualBlock {
            re: self.re / o,
            eps: self.map_eps(|e| e / o),
        }
    }
}
impl<const N: usize, const M: usize> Add<DualBlock<N, M>> for f64 {
    type Output = DualBlock<N, M>;
    fn add(self, o: DualBlock<N, M>) -> DualBlock<N, M> {
        o + self
    }
}
impl<const N: usize, const M: usize> Sub<DualBlock<N, M>> for f64 {
    type Output = DualBlock<N, M>;
    fn sub(self, o: DualBlock<N, M>) -> DualBlock<N, M> {
        -o + self
    }
}
impl<const N: usize, const M: usize> Mul<DualBlock<N, M>> for f64 {
    type Output = DualBlock<N, M>;
    fn mul(self, o: DualBlock<N, M>) -> DualBlock<N, M> {
        o * self
    }
}
impl<const N: usize, const M: usize> Div<DualBlock<N, M>> for f64 {
    type Output = DualBlock<N, M>;
    fn div(self, o: DualBlock<N, M>) -> DualBlock<N, M> {
        DualBlock::cst(self) / o
    }
}

assign_ops!([const N: usize, const M: usize] DualBlock<N, M>);

/// The same formulas as [`Dual`]'s, with `f64` values.
impl<const N: usize, const M: usize> Real for DualBlock<N, M> {
    fn cst(v: f64) -> Self {
        DualBlock {
            re: v,
            eps: [[0.0; N]; M],
        }
    }
    fn value(&self) -> f64 {
        self.re
    }
    elementary_chain_rules!(f64);
}

/// Gradient of a scalar function by `n` forward passes (for small `n`, outside hot loops).
pub fn gradient<F>(f: F, x: &[f64], grad: &mut [f64])
where
    F: Fn(&[Dual<f64>]) -> Dual<f64>,
{
    let mut xd: Vec<Dual<f64>> = x.iter().map(|&v| Dual::cst(v)).collect();
    for i in 0..x.len() {
        xd[i].eps = 1.0;
        grad[i] = f(&xd).eps;
        xd[i].eps = 0.0;
    }
}

/// Jacobian (row-major `m × n`, `m = outputs`) of a vector function `f(x, out)` by `n`
/// forward passes (for small `n`, outside hot loops).
pub fn jacobian<F>(mut f: F, x: &[f64], outputs: usize, jac: &mut [f64])
where
    F: FnMut(&[Dual<f64>], &mut [Dual<f64>]),
{
    let n = x.len();
    let mut xd: Vec<Dual<f64>> = x.iter().map(|&v| Dual::cst(v)).collect();
    let mut od = vec![Dual::cst(0.0); outputs];
    for d in 0..n {
        xd[d].eps = 1.0;
        f(&xd, &mut od);
        for (c, o) in od.iter().enumerate() {
            jac[c * n + d] = o.eps;
        }
        xd[d].eps = 0.0;
    }
}

/// Dense Hessian (row-major `n × n`) of a scalar function by `n(n+1)/2` hyper-dual passes.
pub fn hessian<F>(f: F, x: &[f64], hess: &mut [f64])
where
    F: Fn(&[Dual2]) -> Dual2,
{
    let n = x.len();
    let mut xd: Vec<Dual2> = x.iter().map(|&v| Dual2::seed(v, 0.0, 0.0)).collect();
    for i in 0..n {
        for j in 0..=i {
            xd[i].eps.re = 1.0;
            xd[j].re.eps = 1.0;
            let h = f(&xd).eps.eps;
            hess[i * n + j] = h;
            hess[j * n + i] = h;
            xd[i].eps.re = 0.0;
            xd[j].re.eps = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<T: Real>(x: &[T]) -> T {
        (x[0] * x[1]).sin() + x[0].exp() * x[1].powi(3) - (x[1] * x[1] + 1.0).ln() / x[0]
    }

    #[test]
    fn gradient_matches_analytic() {
        let x = [0.7, -1.3];
        let mut g = [0.0; 2];
        gradient(f, &x, &mut g);
        let (a, b) = (x[0], x[1]);
        let ga = b * (a * b).cos() + a.exp() * b.powi(3) + (b * b + 1.0).ln() / (a * a);
        let gb = a * (a * b).cos() + 3.0 * a.exp() * b * b - 2.0 * b / ((b * b + 1.0) * a);
        assert!((g[0] - ga).abs() < 1e-13 && (g[1] - gb).abs() < 1e-13);
    }

    #[test]
    fn hessian_matches_finite_differences_of_gradient() {
        let x = [0.7, -1.3];
        let mut h = [0.0; 4];
        hessian(f, &x, &mut h);
        let step = 1e-6;
        for j in 0..2 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += step;
            xm[j] -= step;
            let (mut gp, mut gm) = ([0.0; 2], [0.0; 2]);
            gradient(f, &xp, &mut gp);
            gradient(f, &xm, &mut gm);
            for i in 0..2 {
                let fd = (gp[i] - gm[i]) / (2.0 * step);
                assert!(
                    (h[i * 2 + j] - fd).abs() < 1e-7,
                    "{i}{j}: {} vs {fd}",
                    h[i * 2 + j]
                );
            }
        }
    }

    /// Every direction of a block equals a scalar dual seeded in it, bit for bit, through all
    /// elementary functions and both operand orders.
    #[test]
    fn a_dual_block_is_its_directions_scalar_duals() {
        fn g<T: Real>(x: &[T; 3]) -> T {
            let (s, c) = x[0].sin_cos();
            let a = (x[1] * s + 2.0) / (x[2] * x[2] + c.exp()) - x[0].powi(-2) * 1.5;
            let b = (x[0].tan() + x[1].atan() + (x[2] * 0.3).asin() + (x[2] * 0.2).acos()).sqrt();
            let d = x[1].sinh() * x[2].cosh() - x[0].tanh()
                + (x[0] * x[1]).ln().powi(3)
                + x[2].sin() * x[1].cos();
            let e = (-x[2] + 3.0) * (x[0].powf(1.7) - 0.5) + x[1].abs().pow(x[0]);
            let mut r = a * b + d / e;
            r += x[0];
            r -= x[1] * 0.25;
            r *= x[2] + 1.0;
            r /= c + 2.0;
            r
        }
        // opaque to the optimizer: constant folding (e.g. of `powi`, folded as `pow`, which
        // rounds differently) must not reach one side and not the other
        let x = std::hint::black_box([0.7, 1.3, 0.4]);
        let blk: [DualBlock<3, 2>; 3] = std::array::from_fn(|i| {
            let mut v = DualBlock::var(x[i], 0, i);
            v.eps[1][i] = 2.0;
            v
        });
        let y = g(&blk);
        // the operators with an f64 on the left
        let lhs = |v: DualBlock<3, 2>| (1.5 / v + 2.0) * (3.0 - v) * (0.5 * v) + (1.0 + v);
        let lhs_d = |v: Dual<f64>| (1.5 / v + 2.0) * (3.0 - v) * (0.5 * v) + (1.0 + v);
        let (z, zd) = (lhs(blk[0]), lhs_d(Dual::new(x[0], 1.0)));
        assert_eq!((z.re, z.eps[0][0]), (zd.re, zd.eps));
        for (b, scale) in [(0, 1.0), (1, 2.0)] {
            for dir in 0..3 {
                let xd: [Dual<f64>; 3] =
                    std::array::from_fn(|i| Dual::new(x[i], if i == dir { scale } else { 0.0 }));
                let yd = g(&xd);
                assert_eq!(y.re, yd.re);
                assert_eq!(y.eps[b][dir], yd.eps, "block {b} direction {dir}");
            }
        }
        // and the derivative is right
        let step = 1e-6;
        let (mut xp, mut xm) = (x, x);
        xp[1] += step;
        xm[1] -= step;
        let fd = (g(&xp) - g(&xm)) / (2.0 * step);
        assert!((y.eps[0][1] - fd).abs() < 1e-7 * fd.abs().max(1.0));
    }

    #[test]
    fn third_derivative_by_nesting() {
        // d³/dx³ sin(x²) at x
        let x = 0.9_f64;
        let v: Dual3 = Dual::new(
            Dual::new(Dual::new(x, 1.0), Dual::new(1.0, 0.0)),
            Dual::new(Dual::new(1.0, 0.0), Dual::new(0.0, 0.0)),
        );
        let y = (v * v).sin();
        let exact = -12.0 * x * (x * x).sin() - 8.0 * x.powi(3) * (x * x).cos();
        assert!((y.eps.eps.eps - exact).abs() < 1e-12);
    }
}
