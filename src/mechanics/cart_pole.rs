//! A cart-pole (second mechanical system, written as a user of the library would: only public
//! items, `M` and `V` once, derivatives by automatic differentiation).
//!
//! A cart of mass `m_c` on a horizontal rail at position `x`, a uniform pole of mass `m_p` and
//! length `l` hinged on it, angle `θ` counterclockwise from hanging straight down. The pole's
//! centre of mass is at `(x + (l/2) sin θ, −(l/2) cos θ)`, its inertia about it `m_p l²/12`:
//!
//! ```text
//!     T = ½ (m_c + m_p) ẋ² + ½ m_p l cos θ ẋ θ̇ + ½ (m_p l²/3) θ̇²
//!     M = [[m_c + m_p, ½ m_p l cos θ], [½ m_p l cos θ, m_p l²/3]]
//!     V = −½ m_p g l cos θ
//!     f = B u,  B = [1, 0]ᵀ            (a horizontal force on the cart, one control)
//! ```
//!
//! Parameters, in order: `p = (m_c, m_p, l)`. The swing-up task brings the pole from hanging
//! down at rest to upright (`θ = π`) at rest with the cart back at `x = x_f`
//! ([`crate::mechanics::ConfigurationTask`]); the pole tip is `(x + l sin θ, −l cos θ)`.

use crate::ad::Real;
use crate::mechanics::LagrangianSystem;

/// The cart-pole (see the module docs). `g` is gravity in m/s².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartPole {
    /// Gravitational acceleration `g` (m/s²).
    pub g: f64,
}

impl LagrangianSystem<2> for CartPole {
    fn num_controls(&self) -> usize {
        1
    }

    fn param_names(&self) -> Vec<String> {
        ["m_cart", "m_pole", "l_pole"].map(String::from).to_vec()
    }

    fn mass_matrix<T: Real>(&self, q: &[T; 2], p: &[f64]) -> [[T; 2]; 2] {
        let (mc, mp, l) = (p[0], p[1], p[2]);
        let m12 = q[1].cos() * (mp * l * 0.5);
        [[T::cst(mc + mp), m12], [m12, T::cst(mp * l * l / 3.0)]]
    }

    fn potential<T: Real>(&self, q: &[T; 2], p: &[f64]) -> T {
        let (mp, l) = (p[1], p[2]);
        -(q[1].cos() * (mp * l * 0.5 * self.g))
    }

    fn input_matrix(&self, _p: &[f64], b: &mut [f64]) {
        b.copy_from_slice(&[1.0, 0.0]);
    }
}

/// Pole tip position and velocity `(x, y, vx, vy)`.
pub fn pole_tip(q: &[f64; 2], qdot: &[f64; 2], p: &[f64]) -> [f64; 4] {
    let l = p[2];
    let (s, c) = q[1].sin_cos();
    [
        q[0] + l * s,
        -l * c,
        qdot[0] + l * c * qdot[1],
        l * s * qdot[1],
    ]
}
