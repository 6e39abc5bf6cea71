//! Mechanical systems written down as text: `M(q; p)`, `V(q; p)`, `B(p)` and a terminal
//! residual `r(q, q̇; p)` as expressions (the `kind = "lagrangian"` system of problem files).
//!
//! The expressions are parsed once into one hash-consed graph ([`crate::symbolic`]). From
//! `L = ½ Σᵢⱼ vᵢ M_ij(c) vⱼ − V(c)` the graph derives, symbolically and exactly,
//!
//! ```text
//!   L_q = ∂L/∂c,   L_v = ∂L/∂v = M v,   L_qq = ∂²L/∂c²,   L_qv = ∂²L/∂c∂v,   M
//! ```
//!
//! and compiles them into one tape over the inputs `(c, v, p)`: that is
//! [`LagrangianSystem::lagrangian_derivatives`], the integrator's hot path, in `f64` with
//! shared subexpressions. `M` and `V` alone are compiled too and evaluated over any
//! [`Real`], so the nested-dual derivatives of the transcription (exact DMOC Hessians) work
//! unchanged. One [`SymbolicSystem`] value serves every dimension `N` (it implements
//! `LagrangianSystem<N>` for all `N`; using it with `N` other than [`SymbolicSystem::dof`]
//! is a programming error caught by a debug assertion).

use super::{LagDerivs, LagrangianSystem, SystemError, Task};
use crate::ad::{Dual2, Real};
use crate::symbolic::parse::{parse_with_limits, Limits};
use crate::symbolic::{Graph, Id, Tape};

/// An entry of the input matrix: a number or an expression of the parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// A constant entry.
    Number(f64),
    /// An expression of the parameters (not of the coordinates: `B(p)`).
    Expr(String),
}

/// Everything a symbolic system is written with (names and expression texts); the keys in
/// error messages follow the problem-file layout (`system.mass_matrix[i][j]`, …).
#[derive(Debug, Clone, PartialEq)]
pub struct SymbolicSpec {
    /// Names of the coordinates `q₁ … qₙ`; their velocities are written `NAME_dot`.
    pub coordinates: Vec<String>,
    /// Parameter names with their nominal values.
    pub parameters: Vec<(String, f64)>,
    /// `M(q; p)`, `n × n` expressions; symmetric (entries `[i][j]` and `[j][i]` are compared
    /// at five configurations with the nominal parameters, to 1e-12 relative).
    pub mass_matrix: Vec<Vec<String>>,
    /// `V(q; p)`, one expression.
    pub potential: String,
    /// `n × m`.
    pub input_matrix: Vec<Vec<Entry>>,
}

/// A Lagrangian system compiled from expressions (see the module docs).
#[derive(Debug, Clone)]
pub struct SymbolicSystem {
    n: usize,
    m: usize,
    coordinates: Vec<String>,
    params: Vec<String>,
    nominal: Vec<f64>,
    /// `(q; p) → M` (row-major `n²`).
    mass: Tape,
    /// `(q; p) → V`.
    potential: Tape,
    /// `(; p) → B` (row-major `n·m`).
    input: Tape,
    /// `(c, v; p) → (L_q, L_v, L_qq, L_qv, M)`.
    lagrangian: Tape,
}

const RESERVED: [&str; 7] = ["pi", "sin", "cos", "tan", "exp", "log", "sqrt"];

fn check_names(names: &[String], key: &str, taken: &[String]) -> Result<(), String> {
    for (i, name) in names.iter().enumerate() {
        let ok = !name.is_empty()
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !name.starts_with(|c: char| c.is_ascii_digit());
        if !ok {
            return Err(format!(
                "{key}: `{name}` is not a name (letters, digits and `_`, not starting with a digit)"
            ));
        }
        if RESERVED.contains(&name.as_str()) {
            return Err(format!(
                "{key}: `{name}` is reserved (a function or constant)"
            ));
        }
        if names[..i].contains(name) || taken.contains(name) {
            return Err(format!("{key}: the name `{name}` is used twice"));
        }
    }
    Ok(())
}

/// Parse `src` with the given names bound to inputs; errors name `key` and quote `src` whole
/// when it is short (else the error quotes the part around its column).
/// At most [`crate::input::InputKind::Expression`]'s cap long (1 MiB unless
/// `DMOC_MAX_INPUT_MB` says otherwise).
fn parse_with(g: &mut Graph, src: &str, key: &str, names: &[(&str, Id)]) -> Result<Id, String> {
    use crate::input::{cap, InputKind, MAX_INPUT_ENV};
    let resolve = |n: &str| names.iter().find(|(k, _)| *k == n).map(|(_, id)| *id);
    let max_bytes = cap(InputKind::Expression).map_err(|e| format!("{key}: {e}"))?;
    let limits = Limits {
        max_bytes: usize::try_from(max_bytes).unwrap_or(usize::MAX),
        ..Limits::default()
    };
    parse_with_limits(src, g, &resolve, &limits).map_err(|e| {
        let hint = if src.len() > limits.max_bytes {
            format!("; set {MAX_INPUT_ENV}=N to allow N MiB")
        } else {
            String::new()
        };
        match e.near {
            None => format!("{key} = \"{src}\": {e}{hint}"),
            Some(_) => format!("{key} (an expression of {} bytes): {e}{hint}", src.len()),
        }
    })
}

impl SymbolicSystem {
    /// Parse, check and compile a system; the error names the problem-file key.
    pub fn new(spec: &SymbolicSpec) -> Result<Self, SystemError> {
        Self::build(spec).map_err(SystemError::from)
    }

    fn build(spec: &SymbolicSpec) -> Result<Self, String> {
        let n = spec.coordinates.len();
        if n == 0 {
            return Err("system.coordinates: at least one coordinate is needed".into());
        }
        let pnames: Vec<String> = spec.parameters.iter().map(|(k, _)| k.clone()).collect();
        check_names(&spec.coordinates, "system.coordinates", &[])?;
        check_names(&pnames, "system.parameters", &spec.coordinates)?;
        // `NAME_dot` is the velocity of coordinate `NAME` in the terminal residual: a
        // coordinate or parameter of that name would be shadowed (issue 28)
        for (key, names) in [
            ("system.coordinates", &spec.coordinates),
            ("system.parameters", &pnames),
        ] {
            if let Some(name) = names.iter().find(|x| {
                x.strip_suffix("_dot")
                    .is_some_and(|stem| spec.coordinates.iter().any(|c| c == stem))
            }) {
                let stem = name.trim_end_matches("_dot");
                return Err(format!(
                    "{key}: `{name}` is the name of the velocity of coordinate `{stem}` \
                     (in ocp.terminal); rename it"
                ));
            }
        }
        for (name, v) in &spec.parameters {
            if !v.is_finite() {
                return Err(format!(
                    "system.parameters.{name} = {v} is not a finite number"
                ));
            }
        }
        if spec.mass_matrix.len() != n || spec.mass_matrix.iter().any(|r| r.len() != n) {
            let shape: Vec<usize> = spec.mass_matrix.iter().map(|r| r.len()).collect();
            return Err(format!(
                "system.mass_matrix must be {n} × {n} (one row per coordinate), found rows of lengths {shape:?}"
            ));
        }
        let m = spec.input_matrix.first().map_or(0, |r| r.len());
        if spec.input_matrix.len() != n || m == 0 || spec.input_matrix.iter().any(|r| r.len() != m)
        {
            let shape: Vec<usize> = spec.input_matrix.iter().map(|r| r.len()).collect();
            return Err(format!(
                "system.input_matrix must be {n} × m with m ≥ 1 (one row per coordinate, one column per control), found rows of lengths {shape:?}"
            ));
        }
        let np = pnames.len();
        // Inputs: c (0..n), v (n..2n), p (2n..2n+np).
        let mut g = Graph::new();
        let c: Vec<Id> = (0..n).map(|i| g.input(i as u32)).collect();
        let v: Vec<Id> = (0..n).map(|i| g.input((n + i) as u32)).collect();
        let p: Vec<Id> = (0..np).map(|i| g.input((2 * n + i) as u32)).collect();
        let mut qp_names: Vec<(&str, Id)> = spec
            .coordinates
            .iter()
            .map(String::as_str)
            .zip(c.iter().copied())
            .collect();
        let p_names: Vec<(&str, Id)> = pnames
            .iter()
            .map(String::as_str)
            .zip(p.iter().copied())
            .collect();
        qp_names.extend(p_names.iter().copied());

        let mut mass = vec![vec![Id(0); n]; n];
        for i in 0..n {
            for j in 0..n {
                let key = format!("system.mass_matrix[{i}][{j}]");
                mass[i][j] = parse_with(&mut g, &spec.mass_matrix[i][j], &key, &qp_names)?;
            }
        }
        let pot = parse_with(&mut g, &spec.potential, "system.potential", &qp_names)?;
        let mut input = Vec::with_capacity(n * m);
        for i in 0..n {
            for j in 0..m {
                let key = format!("system.input_matrix[{i}][{j}]");
                let id = match &spec.input_matrix[i][j] {
                    Entry::Number(x) if x.is_finite() => g.constant(*x),
                    Entry::Number(x) => return Err(format!("{key} = {x} is not a finite number")),
                    Entry::Expr(src) => parse_with(&mut g, src, &key, &p_names).map_err(|e| {
                        if spec.coordinates.iter().any(|cn| src.contains(cn.as_str())) {
                            format!("{e} (the input matrix may depend on parameters only)")
                        } else {
                            e
                        }
                    })?,
                };
                input.push(id);
            }
        }
        // L = ½ vᵀ M v − V, then its derivatives
        let half = g.constant(0.5);
        let mut kin = g.constant(0.0);
        for i in 0..n {
            for j in 0..n {
                let t = g.mul(v[i], mass[i][j]);
                let t = g.mul(t, v[j]);
                kin = g.add(kin, t);
            }
        }
        let kin = g.mul(half, kin);
        let lag = g.sub(kin, pot);
        let lq: Vec<Id> = (0..n).map(|i| g.diff(lag, i as u32)).collect();
        let lv: Vec<Id> = (0..n).map(|i| g.diff(lag, (n + i) as u32)).collect();
        let mut outs: Vec<Id> = Vec::with_capacity(n * (3 * n + 2));
        outs.extend(&lq);
        outs.extend(&lv);
        for i in 0..n {
            for l in 0..n {
                let d = g.diff(lq[i], l as u32);
                outs.push(d);
            }
        }
        for i in 0..n {
            for j in 0..n {
                let d = g.diff(lq[i], (n + j) as u32);
                outs.push(d);
            }
        }
        let mass_flat: Vec<Id> = mass.iter().flatten().copied().collect();
        outs.extend(&mass_flat);
        // M, V and B tapes read (q; p): remap by compiling with the same input numbering and
        // passing zeros for v (the mass matrix and potential never read v).
        let system = SymbolicSystem {
            n,
            m,
            coordinates: spec.coordinates.clone(),
            params: pnames,
            nominal: spec.parameters.iter().map(|(_, v)| *v).collect(),
            mass: Tape::compile(&g, &mass_flat, 2 * n + np),
            potential: Tape::compile(&g, &[pot], 2 * n + np),
            input: Tape::compile(&g, &input, 2 * n + np),
            lagrangian: Tape::compile(&g, &outs, 2 * n + np),
        };
        system.check_symmetric(&g, &mass)?;
        Ok(system)
    }

    /// `M_ij = M_ji` at the nominal parameters, symbolically or else at a set of fixed
    /// configurations (to rounding).
    fn check_symmetric(&self, g: &Graph, mass: &[Vec<Id>]) -> Result<(), String> {
        let n = self.n;
        let configs: Vec<Vec<f64>> = (0..5)
            .map(|k| {
                (0..n)
                    .map(|i| ((k * 7 + i * 3) as f64 * 0.731).sin() * 2.0)
                    .collect()
            })
            .collect();
        for i in 0..n {
            for j in 0..i {
                if mass[i][j] == mass[j][i] {
                    continue;
                }
                for q in &configs {
                    let mut inputs = q.clone();
                    inputs.extend(std::iter::repeat_n(0.0, n));
                    inputs.extend(&self.nominal);
                    let (a, b) = (g.eval(mass[i][j], &inputs), g.eval(mass[j][i], &inputs));
                    if !((a - b).abs() <= 1e-12 * (a.abs() + b.abs()).max(1e-300)) {
                        return Err(format!(
                            "system.mass_matrix is not symmetric: [{i}][{j}] = {a} but [{j}][{i}] = {b} at q = {q:?}"
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Degrees of freedom `n`.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Names of the coordinates, in order.
    pub fn coordinates(&self) -> &[String] {
        &self.coordinates
    }

    /// Nominal parameter values, in the order of the parameter names.
    pub fn nominal_params(&self) -> &[f64] {
        &self.nominal
    }

    /// Instructions in the compiled `(L_q, L_v, L_qq, L_qv, M)` tape.
    pub fn tape_len(&self) -> usize {
        self.lagrangian.len()
    }
}

impl<const N: usize> LagrangianSystem<N> for SymbolicSystem {
    fn num_controls(&self) -> usize {
        self.m
    }

    fn param_names(&self) -> Vec<String> {
        self.params.clone()
    }

    fn mass_matrix<T: Real>(&self, q: &[T; N], p: &[f64]) -> [[T; N]; N] {
        debug_assert_eq!(N, self.n);
        let mut out = [[T::zero(); N]; N];
        let v = [T::zero(); N];
        self.mass.eval(&[q, &v], p, out.as_flattened_mut());
        out
    }

    fn potential<T: Real>(&self, q: &[T; N], p: &[f64]) -> T {
        let mut out = [T::zero()];
        let v = [T::zero(); N];
        self.potential.eval(&[q, &v], p, &mut out);
        out[0]
    }

    fn input_matrix(&self, p: &[f64], b: &mut [f64]) {
        let z = [0.0; N];
        self.input.eval(&[&z, &z], p, b);
    }

    fn lagrangian_derivatives(&self, c: &[f64; N], v: &[f64; N], p: &[f64]) -> LagDerivs<N> {
        let mut d = LagDerivs::zero();
        // outputs in the order (L_q, L_v, L_qq, L_qv, M)
        let mut buf = [[0.0; N]; 3];
        let mut mats = [[[0.0; N]; N]; 3];
        {
            let [lq, lv, _] = &mut buf;
            let [lqq, lqv, m] = &mut mats;
            self.lagrangian.eval_into(
                &[c, v],
                p,
                &mut [
                    lq,
                    lv,
                    lqq.as_flattened_mut(),
                    lqv.as_flattened_mut(),
                    m.as_flattened_mut(),
                ],
            );
        }
        d.lq = buf[0];
        d.lv = buf[1];
        d.lqq = mats[0];
        d.lqv = mats[1];
        d.m = mats[2];
        d
    }
}

/// A terminal residual `r(q, q̇; p)` written as expressions; `NAME_dot` is the velocity of
/// coordinate `NAME`.
#[derive(Debug, Clone)]
pub struct SymbolicTask {
    n: usize,
    names: Vec<String>,
    tape: Tape,
}

impl SymbolicTask {
    /// `terminal[i]` may use the coordinates, their `_dot` velocities and the parameters.
    pub fn new(
        coordinates: &[String],
        params: &[String],
        terminal: &[String],
    ) -> Result<Self, String> {
        let n = coordinates.len();
        if terminal.is_empty() {
            return Err("ocp.terminal: at least one residual expression is needed".into());
        }
        let dots: Vec<String> = coordinates.iter().map(|c| format!("{c}_dot")).collect();
        if let Some(clash) = dots.iter().find(|d| params.contains(d)) {
            return Err(format!(
                "system.parameters: `{clash}` is the name of a velocity in ocp.terminal"
            ));
        }
        let mut g = Graph::new();
        let mut names: Vec<(&str, Id)> = Vec::new();
        for (i, c) in coordinates.iter().enumerate() {
            names.push((c.as_str(), g.input(i as u32)));
        }
        for (i, d) in dots.iter().enumerate() {
            names.push((d.as_str(), g.input((n + i) as u32)));
        }
        for (i, p) in params.iter().enumerate() {
            names.push((p.as_str(), g.input((2 * n + i) as u32)));
        }
        let mut outs = Vec::with_capacity(terminal.len());
        for (i, src) in terminal.iter().enumerate() {
            outs.push(parse_with(
                &mut g,
                src,
                &format!("ocp.terminal[{i}]"),
                &names,
            )?);
        }
        Ok(SymbolicTask {
            n,
            names: terminal.to_vec(),
            tape: Tape::compile(&g, &outs, 2 * n + params.len()),
        })
    }

    /// Rename the residual components (default: their expression texts).
    pub fn named(mut self, names: Vec<String>) -> Self {
        assert_eq!(names.len(), self.names.len(), "one name per component");
        self.names = names;
        self
    }
}

impl<const N: usize> Task<N> for SymbolicTask {
    fn dim(&self) -> usize {
        self.tape.num_outputs()
    }

    fn component_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], p: &[f64], out: &mut [T]) {
        debug_assert_eq!(N, self.n);
        self.tape.eval(&[q, qdot], p, out);
    }
}

/// Path constraints `lower ≤ g(q̄, q̇, u; p) ≤ upper` written as expressions of the
/// coordinates, their `NAME_dot` velocities, the controls `u1 … um` and the parameters
/// (`[[ocp.path]]`; the arguments of one interval are
/// [`crate::objectives::limits::PathFunction`]'s), compiled into one tape; the Jacobian by
/// forward dual numbers, the weighted Hessian by hyper-dual numbers (both exact).
#[derive(Debug, Clone)]
pub struct SymbolicPath {
    n: usize,
    m: usize,
    /// Inputs after the controls ([`SymbolicPath::with_inputs`]).
    extra: usize,
    names: Vec<String>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    tape: Tape,
}

impl SymbolicPath {
    /// `exprs[c]` with bounds `lower[c] ≤ · ≤ upper[c]` (`±∞`: none); errors name
    /// `ocp.path[c]`.
    pub fn new(
        coordinates: &[String],
        params: &[String],
        controls: usize,
        exprs: &[(String, f64, f64)],
    ) -> Result<Self, String> {
        Self::with_inputs(coordinates, params, controls, &[], exprs)
    }

    /// [`Self::new`] with more inputs named `extra` after the controls: the arguments are
    /// `(q̄, q̇, u, e)` (URDF frame positions, `mechanics/frame_path.rs`).
    pub fn with_inputs(
        coordinates: &[String],
        params: &[String],
        controls: usize,
        extra: &[String],
        exprs: &[(String, f64, f64)],
    ) -> Result<Self, String> {
        let n = coordinates.len();
        let dots: Vec<String> = coordinates.iter().map(|c| format!("{c}_dot")).collect();
        let us: Vec<String> = (1..=controls).map(|j| format!("u{j}")).collect();
        if let Some(clash) = params.iter().find(|p| dots.contains(p) || us.contains(p)) {
            return Err(format!(
                "system.parameters: `{clash}` is the name of a velocity or control in ocp.path"
            ));
        }
        let mut g = Graph::new();
        let mut names: Vec<(&str, Id)> = Vec::new();
        let all = coordinates
            .iter()
            .chain(&dots)
            .chain(&us)
            .chain(extra)
            .chain(params);
        for (i, c) in all.enumerate() {
            names.push((c.as_str(), g.input(i as u32)));
        }
        let mut outs = Vec::with_capacity(exprs.len());
        for (c, (src, lo, up)) in exprs.iter().enumerate() {
            if !(lo <= up) || lo.is_nan() || up.is_nan() {
                return Err(format!(
                    "ocp.path[{c}]: lower ({lo}) must not exceed upper ({up})"
                ));
            }
            if lo.is_infinite() && up.is_infinite() {
                return Err(format!("ocp.path[{c}]: give lower, upper or both"));
            }
            outs.push(parse_with(
                &mut g,
                src,
                &format!("ocp.path[{c}].expr"),
                &names,
            )?);
        }
        Ok(SymbolicPath {
            n,
            m: controls,
            extra: extra.len(),
            names: exprs.iter().map(|e| e.0.clone()).collect(),
            lower: exprs.iter().map(|e| e.1).collect(),
            upper: exprs.iter().map(|e| e.2).collect(),
            tape: Tape::compile(&g, &outs, 2 * n + controls + extra.len() + params.len()),
        })
    }

    /// `g(x)` for `x = (q̄, q̇, u, e)` in any number type.
    pub(crate) fn eval_t<T: Real>(&self, x: &[T], params: &[f64], out: &mut [T]) {
        let (n, m, e) = (self.n, self.m, self.extra);
        let groups = [
            &x[..n],
            &x[n..2 * n],
            &x[2 * n..2 * n + m],
            &x[2 * n + m..2 * n + m + e],
        ];
        self.tape.eval(&groups, params, out);
    }

    /// The names of the constraints (the expressions as written).
    pub(crate) fn set_names(&mut self, names: Vec<String>) {
        self.names = names;
    }
}

impl crate::objectives::limits::PathFunction for SymbolicPath {
    fn count(&self) -> usize {
        self.names.len()
    }
    fn names(&self) -> &[String] {
        &self.names
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn eval(&self, x: &[f64], params: &[f64], out: &mut [f64], jac: Option<&mut [f64]>) {
        self.eval_t(x, params, out);
        if let Some(jac) = jac {
            crate::ad::jacobian(|xd, od| self.eval_t(xd, params, od), x, out.len(), jac);
        }
    }
    fn weighted_hessian(&self, x: &[f64], params: &[f64], w: &[f64], out: &mut [f64]) {
        crate::ad::hessian(
            |xd| {
                let mut od = vec![Dual2::cst(0.0); w.len()];
                self.eval_t(xd, params, &mut od);
                od.iter()
                    .zip(w)
                    .fold(Dual2::cst(0.0), |s, (o, &wc)| s + *o * wc)
            },
            x,
            out,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanics::robot_arm::TwoLinkArm;

    /// The paper's arm, written as text.
    pub(crate) fn arm_spec() -> SymbolicSpec {
        let s = |x: &str| x.to_string();
        SymbolicSpec {
            coordinates: vec![s("t1"), s("t2")],
            parameters: vec![
                (s("L1"), 1.0),
                (s("L2"), 1.0),
                (s("m1"), 1.0),
                (s("m2"), 1.0),
                (s("g"), 9.81),
            ],
            mass_matrix: vec![
                vec![s("(m1/3 + m2)*L1^2"), s("m2*L1*L2*cos(t1 - t2)/2")],
                vec![s("m2*L1*L2*cos(t1 - t2)/2"), s("m2*L2^2/3")],
            ],
            potential: s("(m1/2 + m2)*g*L1*sin(t1) + m2/2*g*L2*sin(t2)"),
            input_matrix: vec![
                vec![Entry::Number(1.0), Entry::Number(-1.0)],
                vec![Entry::Number(0.0), Entry::Number(1.0)],
            ],
        }
    }

    #[test]
    fn the_symbolic_arm_matches_the_hand_coded_one() {
        let sym = SymbolicSystem::new(&arm_spec()).unwrap();
        let arm = TwoLinkArm::default();
        let p_arm = [1.003, 0.998, 1.2, 0.9];
        let p_sym = [1.003, 0.998, 1.2, 0.9, 9.81];
        for (c, v) in [([0.3, -1.1], [0.7, -2.0]), ([-1.2, -2.9], [0.0, 0.1])] {
            let a = LagrangianSystem::<2>::lagrangian_derivatives(&arm, &c, &v, &p_arm);
            let b = LagrangianSystem::<2>::lagrangian_derivatives(&sym, &c, &v, &p_sym);
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-13 * x.abs().max(1.0);
            for i in 0..2 {
                assert!(close(a.lq[i], b.lq[i]), "lq {i}: {} {}", a.lq[i], b.lq[i]);
                assert!(close(a.lv[i], b.lv[i]));
                for j in 0..2 {
                    assert!(close(a.lqq[i][j], b.lqq[i][j]), "lqq");
                    assert!(close(a.lqv[i][j], b.lqv[i][j]), "lqv");
                    assert!(close(a.m[i][j], b.m[i][j]), "m");
                }
            }
        }
        let mut b = [0.0; 4];
        LagrangianSystem::<2>::input_matrix(&sym, &p_sym, &mut b);
        assert_eq!(b, [1.0, -1.0, 0.0, 1.0]);
    }

    #[test]
    fn bad_systems_are_errors_naming_the_key() {
        let mut s = arm_spec();
        s.mass_matrix[1][0] = "m2*L1*L2*sin(t1 - t2)/2".into();
        let e = SymbolicSystem::new(&s).unwrap_err().message;
        assert!(e.contains("not symmetric"), "{e}");
        let mut s = arm_spec();
        s.mass_matrix[0][1] = "m3 * L1".into();
        let e = SymbolicSystem::new(&s).unwrap_err().message;
        assert!(
            e.contains("system.mass_matrix[0][1]") && e.contains("unknown name `m3`"),
            "{e}"
        );
        let mut s = arm_spec();
        s.mass_matrix.pop();
        assert!(SymbolicSystem::new(&s)
            .unwrap_err()
            .message
            .contains("2 × 2"));
        let mut s = arm_spec();
        s.input_matrix[0][0] = Entry::Expr("t1 * 2".into());
        let e = SymbolicSystem::new(&s).unwrap_err().message;
        assert!(e.contains("parameters only"), "{e}");
        let mut s = arm_spec();
        s.coordinates[1] = "t1".into();
        assert!(SymbolicSystem::new(&s)
            .unwrap_err()
            .message
            .contains("used twice"));
        let mut s = arm_spec();
        s.parameters[0].0 = "sin".into();
        assert!(SymbolicSystem::new(&s)
            .unwrap_err()
            .message
            .contains("reserved"));
        let mut s = arm_spec();
        s.coordinates[1] = format!("{}_dot", s.coordinates[0]);
        let e = SymbolicSystem::new(&s).unwrap_err().message;
        assert!(e.contains("velocity of coordinate"), "{e}");
        let mut s = arm_spec();
        s.parameters[0].0 = format!("{}_dot", s.coordinates[1]);
        let e = SymbolicSystem::new(&s).unwrap_err().message;
        assert!(
            e.contains("system.parameters") && e.contains("velocity"),
            "{e}"
        );
        let mut s = arm_spec();
        s.potential = "g *".into();
        let e = SymbolicSystem::new(&s).unwrap_err().message;
        assert!(
            e.contains("system.potential") && e.contains("column"),
            "{e}"
        );
    }

    #[test]
    fn terminal_residuals_read_velocities() {
        let coords = ["a".to_string(), "b".to_string()];
        let params = ["L".to_string()];
        let task = SymbolicTask::new(
            &coords,
            &params,
            &["L*cos(a) - 1".into(), "a_dot + 2*b_dot".into()],
        )
        .unwrap();
        let mut r = [0.0; 2];
        Task::<2>::residual(&task, &[0.5, 0.0], &[1.0, 3.0], &[2.0], &mut r);
        assert!((r[0] - (2.0 * 0.5f64.cos() - 1.0)).abs() < 1e-15);
        assert_eq!(r[1], 7.0);
        let e = SymbolicTask::new(&coords, &params, &["c_dot".into()]).unwrap_err();
        assert!(e.contains("ocp.terminal[0]") && e.contains("c_dot"), "{e}");
    }
}
