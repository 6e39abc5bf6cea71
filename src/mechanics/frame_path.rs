//! Path constraints of URDF robots: expressions of the coordinates, their velocities, the
//! controls, the parameters and the positions of the robot's links.
//!
//! `frame_x("LINK")`, `frame_y("LINK")` and `frame_z("LINK")` (quotes optional) stand for the
//! world coordinates of link `LINK`'s origin at the interval's midpoint configuration `q̄`
//! (m): a floor `frame_z("tool0") >= 0.05`, an obstacle `(frame_x("tool0") − 0.4)^2 +
//! frame_y("tool0")^2 >= 0.1^2`. With `e(q̄)` the link positions the expressions use,
//!
//! ```text
//!   g(q̄, q̇, u; p) = γ(q̄, q̇, u, e(q̄); p)
//!   ∂g/∂q̄ = ∂γ/∂q̄ + ∂γ/∂e · ∂e/∂q̄
//! ```
//!
//! `γ` is one compiled tape ([`SymbolicPath::with_inputs`], the link positions as inputs
//! after the controls) and `e` the robot's forward kinematics
//! ([`UrdfSystem::link_position`]); both run in the same number type, so the Jacobian (dual
//! numbers, one pass per argument) and the weighted Hessian (hyper-dual numbers) of the
//! composition are exact.

use crate::ad::{Dual, Dual2, Real};
use crate::mechanics::symbolic::SymbolicPath;
use crate::mechanics::urdf::UrdfSystem;
use crate::objectives::limits::PathFunction;

/// Path constraints with link positions of a URDF robot of `N` coordinates.
#[derive(Debug, Clone)]
pub struct FramePath<const N: usize> {
    sys: UrdfSystem,
    /// The link positions the expressions use: `(link, axis)`, axis 0, 1, 2 for x, y, z.
    frames: Vec<(usize, usize)>,
    path: SymbolicPath,
}

/// The name of the tape input standing for the `k`-th link position.
fn input_name(k: usize) -> String {
    format!("__frame{k}")
}

/// `src` with every `frame_x/y/z("LINK")` replaced by an input name; the link positions are
/// added to `frames` (each `(link, axis)` once). Errors name `key`.
fn replace_frames(
    src: &str,
    key: &str,
    sys: &UrdfSystem,
    frames: &mut Vec<(usize, usize)>,
) -> Result<String, String> {
    let mut out = String::with_capacity(src.len());
    let mut rest = src;
    while let Some(at) = rest.find("frame_") {
        let (before, tail) = rest.split_at(at);
        out.push_str(before);
        let axis = match tail.as_bytes().get(6) {
            Some(b'x') => 0,
            Some(b'y') => 1,
            Some(b'z') => 2,
            _ => {
                return Err(format!(
                    "{key}: `{}` is not frame_x, frame_y or frame_z",
                    tail.split(|c: char| !c.is_alphanumeric() && c != '_')
                        .next()
                        .unwrap_or(tail)
                ))
            }
        };
        let args = tail[7..].trim_start();
        let Some(inner) = args.strip_prefix('(') else {
            return Err(format!(
                "{key}: frame_{} needs a link name in parentheses, as frame_z(\"tool0\")",
                ["x", "y", "z"][axis]
            ));
        };
        let Some(close) = inner.find(')') else {
            return Err(format!(
                "{key}: frame_{}( has no closing parenthesis",
                ["x", "y", "z"][axis]
            ));
        };
        let name = inner[..close]
            .trim()
            .trim_matches(|c| c == '"' || c == '\'');
        let link = sys.link_index(name).ok_or_else(|| {
            format!(
                "{key}: `{name}` is not a link of the robot (links: {:?})",
                sys.link_names()
            )
        })?;
        let k = match frames.iter().position(|f| *f == (link, axis)) {
            Some(k) => k,
            None => {
                frames.push((link, axis));
                frames.len() - 1
            }
        };
        out.push_str(&input_name(k));
        rest = &inner[close + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

impl<const N: usize> FramePath<N> {
    /// `exprs[c]` with bounds `lower[c] ≤ · ≤ upper[c]` over the coordinates, `NAME_dot`,
    /// `u1 … um`, the parameters and `frame_x/y/z("LINK")`; errors name `ocp.path[c]`.
    pub fn new(
        sys: &UrdfSystem,
        coordinates: &[String],
        params: &[String],
        controls: usize,
        exprs: &[(String, f64, f64)],
    ) -> Result<Self, String> {
        let mut frames = Vec::new();
        let mut replaced = Vec::with_capacity(exprs.len());
        for (c, (src, lo, up)) in exprs.iter().enumerate() {
            let text = replace_frames(src, &format!("ocp.path[{c}].expr"), sys, &mut frames)?;
            replaced.push((text, *lo, *up));
        }
        let inputs: Vec<String> = (0..frames.len()).map(input_name).collect();
        let mut path =
            SymbolicPath::with_inputs(coordinates, params, controls, &inputs, &replaced)?;
        path.set_names(exprs.iter().map(|e| e.0.clone()).collect());
        Ok(FramePath {
            sys: sys.clone(),
            frames,
            path,
        })
    }

    /// `g(x)` of `x = (q̄, q̇, u)` in any number type (`ext` holds `x` and the link positions).
    fn eval_t<T: Real>(&self, x: &[T], params: &[f64], ext: &mut Vec<T>, out: &mut [T]) {
        let q: [T; N] = std::array::from_fn(|i| x[i]);
        ext.clear();
        ext.extend_from_slice(x);
        let mut last = None;
        for &(link, axis) in &self.frames {
            // one forward kinematics per link (its axes follow each other in `frames` or not)
            let pos = match last {
                Some((l, p)) if l == link => p,
                _ => self.sys.link_position(link, &q, params),
            };
            last = Some((link, pos));
            ext.push(pos[axis]);
        }
        self.path.eval_t(ext, params, out);
    }
}

impl<const N: usize> PathFunction for FramePath<N> {
    fn count(&self) -> usize {
        self.path.count()
    }
    fn names(&self) -> &[String] {
        self.path.names()
    }
    fn lower(&self) -> &[f64] {
        self.path.lower()
    }
    fn upper(&self) -> &[f64] {
        self.path.upper()
    }
    fn eval(&self, x: &[f64], params: &[f64], out: &mut [f64], jac: Option<&mut [f64]>) {
        let mut ext = Vec::with_capacity(x.len() + self.frames.len());
        self.eval_t(x, params, &mut ext, out);
        if let Some(jac) = jac {
            let mut ed: Vec<Dual<f64>> = Vec::with_capacity(ext.capacity());
            crate::ad::jacobian(
                |xd, od| self.eval_t(xd, params, &mut ed, od),
                x,
                out.len(),
                jac,
            );
        }
    }
    fn weighted_hessian(&self, x: &[f64], params: &[f64], w: &[f64], out: &mut [f64]) {
        crate::ad::hessian(
            |xd| {
                let mut ext = Vec::with_capacity(xd.len() + self.frames.len());
                let mut od = vec![Dual2::cst(0.0); w.len()];
                self.eval_t(xd, params, &mut ext, &mut od);
                od.iter()
                    .zip(w)
                    .fold(Dual2::cst(0.0), |s, (o, &wc)| s + *o * wc)
            },
            x,
            out,
        );
    }
}
