//! [`NlProblem`]: an `.nl` model as an [`Nlp`] with exact first and second derivatives.
//!
//! Set-up (once): every objective/constraint body is split into constant + linear part +
//! weighted elements (`super::tape::split`), the elements are compiled into one
//! `Tape`, and the sparsity structures are built: the Jacobian row of constraint `i` is
//! the union of its `J` variables, its top-level linear variables and its elements'
//! variables; the Hessian pattern is the union over all elements of the lower triangles of
//! `S_e × S_e`. Index maps from element-local positions to pattern entries are stored, so an
//! evaluation only runs tapes and scatters (no search, no allocation).

use std::collections::HashMap;

use super::reader::NlModel;
use super::tape::{split, Tape};
use crate::error::Error;
use crate::nlp::{EvalError, EvalResult, Nlp, Pattern};

/// What to do with integer variables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IntegerPolicy {
    /// Solve the continuous relaxation and record a warning.
    #[default]
    Relax,
    /// Refuse the file.
    Refuse,
}

/// Options for turning an `.nl` model into a problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlOptions {
    /// Objective to use, 1-based as AMPL's `objno`; 0 means none (feasibility problem).
    pub objno: usize,
    /// What to do with integer variables (default: relax them, with a warning).
    pub integer: IntegerPolicy,
    /// Largest total size `Σ |S_e|²` of element Hessians for which the exact Hessian is set
    /// up; above it the problem offers no Hessian (quasi-Newton) and records a warning.
    pub max_hessian_work: usize,
}

impl Default for NlOptions {
    fn default() -> Self {
        NlOptions {
            objno: 1,
            integer: IntegerPolicy::Relax,
            max_hessian_work: 50_000_000,
        }
    }
}

/// A function `c + aᵀx + Σ w_e φ_e`: elements `elems` of the tape.
#[derive(Debug, Clone)]
struct Func {
    constant: f64,
    linear: Vec<(usize, f64)>,
    elems: std::ops::Range<usize>,
}

/// An `.nl` problem ready for the solvers.
#[derive(Debug, Clone)]
pub struct NlProblem {
    /// The file's model as read.
    pub model: NlModel,
    /// Problem name (file stem or header comment).
    pub name: String,
    /// Messages about relaxations or fallbacks made while setting up.
    pub warnings: Vec<String>,
    /// `+1` for minimization, `-1` when the file's objective is maximized (the solvers then
    /// minimize `-f`).
    pub sign: f64,
    /// Index of the objective used (`None`: feasibility problem).
    pub objective_index: Option<usize>,
    tape: Tape,
    obj: Func,
    cons: Vec<Func>,
    jac: Pattern,
    /// Constant Jacobian values (linear parts).
    jac_base: Vec<f64>,
    /// Jacobian entry of each element-local variable (parallel to the tape's variables).
    elem_jac: Vec<u32>,
    elem_jac_start: Vec<usize>,
    hess: Option<Pattern>,
    /// Per element: offset into `elem_hess`, which holds `nv × nv` entry indices
    /// (`u32::MAX` for upper-triangle positions).
    elem_hess_start: Vec<usize>,
    elem_hess: Vec<u32>,
    /// Per element: the local variables whose Hessian column is structurally nonzero.
    elem_seeds: Vec<Vec<u32>>,
}

impl NlProblem {
    /// Build the problem from a parsed model.
    pub fn new(model: NlModel, name: &str, opts: &NlOptions) -> Result<Self, Error> {
        let h = &model.header;
        let (n, m) = (h.n, h.m);
        let mut warnings = Vec::new();
        let nint = h.num_integer();
        if nint > 0 {
            match opts.integer {
                IntegerPolicy::Refuse => {
                    return Err(Error::InvalidProblem(format!(
                        "{name}: {nint} integer variables (integer=refuse); dmoc solves continuous problems only"
                    )))
                }
                IntegerPolicy::Relax => warnings.push(format!(
                    "{nint} integer variables are treated as continuous (relaxation)"
                )),
            }
        }
        let objective_index = if opts.objno == 0 || h.nobj == 0 {
            None
        } else if opts.objno > h.nobj {
            return Err(Error::InvalidOption {
                name: "objno".into(),
                reason: format!(
                    "objective {} requested, the file has {}",
                    opts.objno, h.nobj
                ),
            });
        } else {
            Some(opts.objno - 1)
        };
        let sign = match objective_index {
            Some(k) if model.obj_maximize[k] => -1.0,
            _ => 1.0,
        };

        let mut tape = Tape::default();
        let (mut memo, mut locals) = (HashMap::new(), HashMap::new());
        let mut build = |root: Option<u32>, lin: &[(usize, f64)], tape: &mut Tape| -> Func {
            let mut linear: Vec<(usize, f64)> = lin.to_vec();
            let start = tape.elems.len();
            let mut constant = 0.0;
            if let Some(r) = root {
                let (c, l, el) = split(&model.arena, r);
                constant = c;
                linear.extend(l);
                for (id, w) in el {
                    tape.compile(&model.arena, id, w, &mut memo, &mut locals);
                }
            }
            Func {
                constant,
                linear,
                elems: start..tape.elems.len(),
            }
        };
        let obj = match objective_index {
            Some(k) => build(Some(model.obj_expr[k]), &model.obj_linear[k], &mut tape),
            None => build(None, &[], &mut tape),
        };
        let cons: Vec<Func> = (0..m)
            .map(|i| build(Some(model.con_expr[i]), &model.con_linear[i], &mut tape))
            .collect();

        // Jacobian structure.
        let mut jac = Pattern::empty(m, n);
        let mut jac_base = Vec::new();
        let mut mark = vec![usize::MAX; n];
        let mut pos = vec![0u32; n];
        let mut elem_jac = Vec::new();
        let mut elem_jac_start = vec![0usize; tape.elems.len()];
        for (i, f) in cons.iter().enumerate() {
            let mut entry = |j: usize, jac: &mut Pattern, jac_base: &mut Vec<f64>| -> u32 {
                if mark[j] != i {
                    mark[j] = i;
                    pos[j] = jac.nnz() as u32;
                    jac.push(i, j);
                    jac_base.push(0.0);
                }
                pos[j]
            };
            for &(j, c) in &f.linear {
                let k = entry(j, &mut jac, &mut jac_base);
                jac_base[k as usize] += c;
            }
            for e in f.elems.clone() {
                elem_jac_start[e] = elem_jac.len();
                for &j in tape.elem_vars(e) {
                    let k = entry(j as usize, &mut jac, &mut jac_base);
                    elem_jac.push(k);
                }
            }
        }

        // Hessian structure.
        let work: usize = (0..tape.elems.len())
            .map(|e| tape.elem_vars(e).len().pow(2))
            .sum();
        let (hess, elem_hess_start, elem_hess, elem_seeds) = if work <= opts.max_hessian_work {
            let mut map: HashMap<(u32, u32), u32> = HashMap::new();
            let mut hp = Pattern::empty(n, n);
            let mut starts = vec![0usize; tape.elems.len() + 1];
            let mut seeds: Vec<Vec<u32>> = vec![Vec::new(); tape.elems.len()];
            let mut idx = Vec::with_capacity(work);
            let mut pat = Vec::new();
            for e in 0..tape.elems.len() {
                starts[e] = idx.len();
                let vars = tape.elem_vars(e);
                let nv = vars.len();
                if nv <= 128 {
                    tape.hessian_pattern(e, &mut pat);
                } else {
                    // Large elements: the dense pattern (the analysis would cost nv² per
                    // instruction).
                    pat.clear();
                    pat.resize(nv * nv, true);
                }
                for (l, &gl) in vars.iter().enumerate() {
                    let mut any = false;
                    for (p, &gp) in vars.iter().enumerate() {
                        if gp >= gl && pat[p * nv + l] {
                            any = true;
                            let next = map.len() as u32;
                            let k = *map.entry((gp, gl)).or_insert_with(|| {
                                hp.push(gp as usize, gl as usize);
                                next
                            });
                            idx.push(k);
                        } else {
                            idx.push(u32::MAX);
                        }
                    }
                    // Seed l is needed if column l has entries in the lower or upper part.
                    if any || (0..nv).any(|p| pat[p * nv + l]) {
                        seeds[e].push(l as u32);
                    }
                }
            }
            starts[tape.elems.len()] = idx.len();
            (Some(hp), starts, idx, seeds)
        } else {
            warnings.push(format!(
                "element Hessians too large ({work} entries > {}); no exact Hessian, the solver uses quasi-Newton",
                opts.max_hessian_work
            ));
            (None, Vec::new(), Vec::new(), Vec::new())
        };

        Ok(NlProblem {
            name: name.to_string(),
            warnings,
            sign,
            objective_index,
            tape,
            obj,
            cons,
            jac,
            jac_base,
            elem_jac,
            elem_jac_start,
            hess,
            elem_hess_start,
            elem_hess,
            elem_seeds,
            model,
        })
    }

    /// The file's objective value for the solver's (sign-adjusted) value.
    pub fn file_objective(&self, solver_objective: f64) -> f64 {
        self.sign * solver_objective
    }

    /// Number of tape instructions and elements (for reports and benchmarks).
    pub fn tape_size(&self) -> (usize, usize) {
        (self.tape.len(), self.tape.elems.len())
    }

    fn eval_func(tape: &mut Tape, f: &Func, x: &[f64]) -> f64 {
        let mut s = f.constant;
        for &(j, c) in &f.linear {
            s += c * x[j];
        }
        for e in f.elems.clone() {
            let w = tape.elems[e].coef;
            s += w * tape.forward(e, x);
        }
        s
    }
}

fn not_finite(what: &str, i: usize) -> EvalError {
    EvalError::new(format!(
        "{what} {i} is not finite at this point (e.g. log or sqrt of a negative number, division by zero)"
    ))
}

impl Nlp for NlProblem {
    fn num_variables(&self) -> usize {
        self.model.header.n
    }
    fn num_constraints(&self) -> usize {
        self.model.header.m
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.model.x_lower);
        upper.copy_from_slice(&self.model.x_upper);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.model.g_lower);
        upper.copy_from_slice(&self.model.g_upper);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.model.x0);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        let f = self.sign * Self::eval_func(&mut self.tape, &self.obj, x);
        if f.is_finite() {
            Ok(f)
        } else {
            Err(not_finite("objective", 0))
        }
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        grad.fill(0.0);
        for &(j, c) in &self.obj.linear {
            grad[j] += self.sign * c;
        }
        for e in self.obj.elems.clone() {
            self.tape.forward(e, x);
            self.tape.reverse(e);
            let w = self.sign * self.tape.elems[e].coef;
            let nv = self.tape.elem_vars(e).len();
            for l in 0..nv {
                let j = self.tape.elem_vars(e)[l] as usize;
                grad[j] += w * self.tape.g[l];
            }
        }
        match grad.iter().position(|v| !v.is_finite()) {
            Some(j) => Err(not_finite("gradient entry", j)),
            None => Ok(()),
        }
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        for (i, f) in self.cons.iter().enumerate() {
            g[i] = Self::eval_func(&mut self.tape, f, x);
            if !g[i].is_finite() {
                return Err(not_finite("constraint", i));
            }
        }
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        self.jac.clone()
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        values.copy_from_slice(&self.jac_base);
        let start = self.obj.elems.end;
        for e in start..self.tape.elems.len() {
            self.tape.forward(e, x);
            self.tape.reverse(e);
            let w = self.tape.elems[e].coef;
            let base = self.elem_jac_start[e];
            let nv = self.tape.elem_vars(e).len();
            for l in 0..nv {
                values[self.elem_jac[base + l] as usize] += w * self.tape.g[l];
            }
        }
        match values.iter().position(|v| !v.is_finite()) {
            Some(k) => Err(not_finite("Jacobian entry", k)),
            None => Ok(()),
        }
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        self.hess.clone()
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        if self.hess.is_none() {
            return Err(EvalError::new("this problem has no exact Hessian"));
        }
        values.fill(0.0);
        let nfun = 1 + self.cons.len();
        for fi in 0..nfun {
            let (scale, elems) = if fi == 0 {
                (obj_factor * self.sign, self.obj.elems.clone())
            } else {
                (lambda[fi - 1], self.cons[fi - 1].elems.clone())
            };
            if scale == 0.0 {
                continue;
            }
            for e in elems {
                let w = scale * self.tape.elems[e].coef;
                let nv = self.tape.elem_vars(e).len();
                let seeds = &self.elem_seeds[e];
                if seeds.is_empty() {
                    continue;
                }
                self.tape.forward(e, x);
                let base = self.elem_hess_start[e];
                let map = &self.elem_hess;
                self.tape.hessian_columns(e, seeds, |l, col| {
                    let row = &map[base + l * nv..base + (l + 1) * nv];
                    for (p, &k) in row.iter().enumerate() {
                        if k != u32::MAX {
                            values[k as usize] += w * col[p];
                        }
                    }
                });
            }
        }
        match values.iter().position(|v| !v.is_finite()) {
            Some(k) => Err(not_finite("Hessian entry", k)),
            None => Ok(()),
        }
    }
}
