//! Compiled evaluation tapes: values, gradients and exact Hessians of expression elements.
//!
//! # What is computed
//! Each objective and constraint body of an `.nl` file is split (see [`split`]) into
//!
//! ```text
//!     f(x) = c + Σⱼ aⱼ xⱼ + Σₑ wₑ φₑ(x_{Sₑ})
//! ```
//!
//! a constant, a linear part (from the `J`/`G` segments and from top-level linear terms;
//! it never touches a tape) and *elements* `φₑ` — the nonlinear terms of top-level sums
//! (through `+`, `-`, unary minus, multiplication or division by constants), each depending
//! on a small variable set `Sₑ`. This is the partially separable structure that CUTE-style
//! models have, and it keeps dense work per element small.
//!
//! Every element is compiled once into a straight-line tape (post-order, shared subgraphs —
//! defined variables — evaluated once per element). With `vᵢ = opᵢ(v_{a}, v_{b})`:
//! - **forward**: values `vᵢ` (and the branch selected by `min`, `max`, `if`);
//! - **gradient** (reverse mode): adjoints `v̄ᵢ = ∂φ/∂vᵢ`, from `v̄_out = 1` backwards,
//!   `v̄ₐ += ∂opᵢ/∂vₐ · v̄ᵢ`; the adjoints of the variable loads are `∇φ`;
//! - **Hessian** (forward-over-reverse): for a seed direction `d = e_l` (one per variable
//!   of the element) tangents `v̇ᵢ = Σ ∂opᵢ/∂vₐ v̇ₐ` and second-order adjoints
//!   `v̄̇ₐ += ∂opᵢ/∂vₐ · v̄̇ᵢ + v̄ᵢ · Σ_b ∂²opᵢ/∂vₐ∂v_b · v̇_b`, which give the Hessian-vector
//!   product `∇²φ · e_l` (column `l` of the element Hessian) at the variable loads. The
//!   Lagrangian Hessian `σ∇²f + Σλᵢ∇²gᵢ` is the weighted sum of the element Hessians
//!   (weights `σ·wₑ` and `λᵢ·wₑ`), scattered into a lower-triangle pattern built once.
//!
//! Per evaluation nothing is allocated: value, adjoint, tangent and partial-derivative
//! buffers are sized once for the longest element. Piecewise-constant operators (rounding,
//! comparisons, logic) have zero derivative; `abs`, `min`, `max` and `if` use the derivative
//! of the active piece (`abs'(0) = 0`).

use std::collections::HashMap;

use super::expr::{pow, Arena, ExprId, Node, Op};

/// A tape operation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TOp {
    Const,
    /// `a` = global variable, `b` = local index in the element.
    Var,
    /// `v_a ^ k`.
    PowK,
    /// `k ^ v_b`.
    CPow,
    Op(Op),
}

#[derive(Debug, Clone, Copy)]
struct Instr {
    op: TOp,
    a: u32,
    b: u32,
    c: u32,
    k: f64,
}

/// One compiled element `w · φ(x_S)`.
#[derive(Debug, Clone, Copy)]
pub struct Elem {
    start: u32,
    len: u32,
    vstart: u32,
    nv: u32,
    /// The weight `w`.
    pub coef: f64,
}

/// All elements of a problem, concatenated, with the scratch space for evaluating them.
#[derive(Debug, Clone, Default)]
pub struct Tape {
    code: Vec<Instr>,
    args: Vec<u32>,
    pub elems: Vec<Elem>,
    /// Global variable of each element-local variable.
    vars: Vec<u32>,
    // Scratch, sized for the longest element.
    v: Vec<f64>,
    adj: Vec<f64>,
    tan: Vec<f64>,
    adt: Vec<f64>,
    sel: Vec<u32>,
    d: Vec<[f64; 5]>,
    /// Gradient / Hessian column of the current element, by local variable.
    pub g: Vec<f64>,
    pub hcol: Vec<f64>,
}

/// Result of [`split`]: constant, linear terms `(variable, coefficient)`, and weighted
/// elements `(root, weight)`.
pub type Split = (f64, Vec<(usize, f64)>, Vec<(ExprId, f64)>);

/// Split a function body into constant, linear terms and weighted nonlinear elements.
pub fn split(arena: &Arena, root: ExprId) -> Split {
    let mut constant = 0.0;
    let mut linear = Vec::new();
    let mut elems = Vec::new();
    let mut work = vec![(root, 1.0f64)];
    while let Some((id, w)) = work.pop() {
        match *arena.node(id) {
            Node::Num(c) => constant += w * c,
            Node::Var(j) => linear.push((j as usize, w)),
            Node::Nary(Op::Sum, s, l) => {
                for &c in arena.list(s, l).iter().rev() {
                    work.push((c, w));
                }
            }
            Node::Binary(Op::Plus, a, b) => {
                work.push((b, w));
                work.push((a, w));
            }
            Node::Binary(Op::Minus, a, b) => {
                work.push((b, -w));
                work.push((a, w));
            }
            Node::Unary(Op::Neg, a) => work.push((a, -w)),
            Node::Binary(Op::Mult, a, b) => match (arena.node(a), arena.node(b)) {
                (&Node::Num(c), _) => {
                    if c != 0.0 {
                        work.push((b, w * c))
                    }
                }
                (_, &Node::Num(c)) => {
                    if c != 0.0 {
                        work.push((a, w * c))
                    }
                }
                _ => elems.push((id, w)),
            },
            Node::Binary(Op::Div, a, b) => match arena.node(b) {
                &Node::Num(c) if c != 0.0 && c.is_finite() => work.push((a, w / c)),
                _ => elems.push((id, w)),
            },
            _ => elems.push((id, w)),
        }
    }
    (constant, linear, elems)
}

#[inline]
fn sign(u: f64) -> f64 {
    if u > 0.0 {
        1.0
    } else if u < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// First and second derivative of a unary operator at `u` with value `y`.
#[inline]
fn unary_d(op: Op, u: f64, y: f64) -> (f64, f64) {
    use Op::*;
    match op {
        Abs => (sign(u), 0.0),
        Neg => (-1.0, 0.0),
        Tanh => (1.0 - y * y, -2.0 * y * (1.0 - y * y)),
        Tan => (1.0 + y * y, 2.0 * y * (1.0 + y * y)),
        Sqrt => (0.5 / y, -0.25 / (y * u)),
        Sinh => (u.cosh(), y),
        Sin => (u.cos(), -y),
        Cosh => (u.sinh(), y),
        Cos => (-u.sin(), -y),
        Log10 => {
            let l = std::f64::consts::LN_10;
            (1.0 / (u * l), -1.0 / (u * u * l))
        }
        Log => (1.0 / u, -1.0 / (u * u)),
        Exp => (y, y),
        Atanh => {
            let s = 1.0 - u * u;
            (1.0 / s, 2.0 * u / (s * s))
        }
        Atan => {
            let s = 1.0 + u * u;
            (1.0 / s, -2.0 * u / (s * s))
        }
        Asinh => {
            let s = 1.0 + u * u;
            (1.0 / s.sqrt(), -u / (s * s.sqrt()))
        }
        Asin => {
            let s = 1.0 - u * u;
            (1.0 / s.sqrt(), u / (s * s.sqrt()))
        }
        Acosh => {
            let s = u * u - 1.0;
            (1.0 / s.sqrt(), -u / (s * s.sqrt()))
        }
        Acos => {
            let s = 1.0 - u * u;
            (-1.0 / s.sqrt(), -u / (s * s.sqrt()))
        }
        Pow2 => (2.0 * u, 2.0),
        _ => (0.0, 0.0),
    }
}

/// `[∂u, ∂w, ∂uu, ∂uw, ∂ww]` of a binary operator at `(u, w)` with value `y`.
#[inline]
fn binary_d(op: Op, u: f64, w: f64, y: f64) -> [f64; 5] {
    use Op::*;
    match op {
        Plus => [1.0, 1.0, 0.0, 0.0, 0.0],
        Minus => [1.0, -1.0, 0.0, 0.0, 0.0],
        Mult => [w, u, 0.0, 1.0, 0.0],
        Div => {
            let r = 1.0 / w;
            [r, -u * r * r, 0.0, -r * r, 2.0 * u * r * r * r]
        }
        Rem => [1.0, -(u / w).trunc(), 0.0, 0.0, 0.0],
        Pow | Pow1 | CPow => {
            let lu = u.ln();
            let p1 = pow(u, w - 1.0);
            [
                w * p1,
                y * lu,
                w * (w - 1.0) * pow(u, w - 2.0),
                p1 * (1.0 + w * lu),
                y * lu * lu,
            ]
        }
        Less if u - w > 0.0 => [1.0, -1.0, 0.0, 0.0, 0.0],
        Atan2 => {
            let r = u * u + w * w;
            let r2 = r * r;
            [
                w / r,
                -u / r,
                -2.0 * u * w / r2,
                (u * u - w * w) / r2,
                2.0 * u * w / r2,
            ]
        }
        _ => [0.0; 5],
    }
}

#[inline]
fn powk_d(u: f64, k: f64) -> (f64, f64) {
    if k == 0.0 {
        (0.0, 0.0)
    } else if k == 1.0 {
        (1.0, 0.0)
    } else if k == 2.0 {
        (2.0 * u, 2.0)
    } else {
        (k * pow(u, k - 1.0), k * (k - 1.0) * pow(u, k - 2.0))
    }
}

/// Operands read by an instruction (for selection ops, all candidates).
enum Kind {
    Leaf,
    Unary,
    Binary,
    Select,
    Sum,
    Constant,
}

#[inline]
fn kind(op: TOp) -> Kind {
    match op {
        TOp::Const | TOp::Var => Kind::Leaf,
        TOp::PowK | TOp::CPow => Kind::Unary,
        TOp::Op(o) => {
            if o.is_piecewise_constant() {
                Kind::Constant
            } else {
                match o {
                    Op::Sum => Kind::Sum,
                    Op::Min | Op::Max | Op::If | Op::ImpElse => Kind::Select,
                    o if matches!(o.arity(), super::expr::Arity::Unary) => Kind::Unary,
                    _ => Kind::Binary,
                }
            }
        }
    }
}

impl Tape {
    /// Compile the expression `root` as a new element with weight `coef`; returns its index.
    /// `memo` and `locals` are scratch maps (cleared here).
    pub fn compile(
        &mut self,
        arena: &Arena,
        root: ExprId,
        coef: f64,
        memo: &mut HashMap<ExprId, u32>,
        locals: &mut HashMap<u32, u32>,
    ) -> usize {
        memo.clear();
        locals.clear();
        let start = self.code.len();
        let vstart = self.vars.len();
        let mut stack: Vec<(ExprId, bool)> = vec![(root, false)];
        let mut kids = Vec::new();
        while let Some((id, expanded)) = stack.pop() {
            if memo.contains_key(&id) {
                continue;
            }
            if !expanded {
                stack.push((id, true));
                arena.children(id, &mut kids);
                for &c in kids.iter().rev() {
                    if !memo.contains_key(&c) {
                        stack.push((c, false));
                    }
                }
                continue;
            }
            let slot = |c: ExprId| memo[&c];
            let ins = match *arena.node(id) {
                Node::Num(k) => Instr {
                    op: TOp::Const,
                    a: 0,
                    b: 0,
                    c: 0,
                    k,
                },
                Node::Var(j) => {
                    let nloc = locals.len() as u32;
                    let l = *locals.entry(j).or_insert_with(|| {
                        self.vars.push(j);
                        nloc
                    });
                    Instr {
                        op: TOp::Var,
                        a: j,
                        b: l,
                        c: 0,
                        k: 0.0,
                    }
                }
                Node::Unary(op, a) => Instr {
                    op: TOp::Op(op),
                    a: slot(a),
                    b: slot(a),
                    c: 0,
                    k: 0.0,
                },
                Node::Binary(op, a, b) => {
                    let konst = |e: ExprId| match arena.node(e) {
                        Node::Num(k) => Some(*k),
                        _ => None,
                    };
                    match op {
                        Op::Pow | Op::Pow1 if konst(b).is_some() => Instr {
                            op: TOp::PowK,
                            a: slot(a),
                            b: slot(a),
                            c: 0,
                            k: konst(b).unwrap_or(1.0),
                        },
                        Op::Pow | Op::CPow if konst(a).is_some() => Instr {
                            op: TOp::CPow,
                            a: slot(b),
                            b: slot(b),
                            c: 0,
                            k: konst(a).unwrap_or(1.0),
                        },
                        _ => Instr {
                            op: TOp::Op(op),
                            a: slot(a),
                            b: slot(b),
                            c: 0,
                            k: 0.0,
                        },
                    }
                }
                Node::Ternary(op, a, b, c) => Instr {
                    op: TOp::Op(op),
                    a: slot(a),
                    b: slot(b),
                    c: slot(c),
                    k: 0.0,
                },
                Node::Nary(op, s, l) => {
                    let astart = self.args.len() as u32;
                    for &c in arena.list(s, l) {
                        let sl = slot(c);
                        self.args.push(sl);
                    }
                    Instr {
                        op: TOp::Op(op),
                        a: astart,
                        b: l,
                        c: 0,
                        k: 0.0,
                    }
                }
            };
            let local = (self.code.len() - start) as u32;
            self.code.push(ins);
            memo.insert(id, local);
        }
        let e = Elem {
            start: start as u32,
            len: (self.code.len() - start) as u32,
            vstart: vstart as u32,
            nv: (self.vars.len() - vstart) as u32,
            coef,
        };
        let len = e.len as usize;
        if self.v.len() < len {
            self.v.resize(len, 0.0);
            self.adj.resize(len, 0.0);
            self.tan.resize(len, 0.0);
            self.adt.resize(len, 0.0);
            self.sel.resize(len, 0);
            self.d.resize(len, [0.0; 5]);
        }
        if self.g.len() < e.nv as usize {
            self.g.resize(e.nv as usize, 0.0);
            self.hcol.resize(e.nv as usize, 0.0);
        }
        self.elems.push(e);
        self.elems.len() - 1
    }

    /// Global variables of element `e`, in local order.
    pub fn elem_vars(&self, e: usize) -> &[u32] {
        let el = &self.elems[e];
        &self.vars[el.vstart as usize..(el.vstart + el.nv) as usize]
    }

    /// Total number of instructions.
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// Value `φₑ(x)` (without the weight). Leaves the values in the scratch buffer.
    pub fn forward(&mut self, e: usize, x: &[f64]) -> f64 {
        let el = self.elems[e];
        let code = &self.code[el.start as usize..(el.start + el.len) as usize];
        let v = &mut self.v;
        let sel = &mut self.sel;
        for (i, ins) in code.iter().enumerate() {
            let (a, b) = (ins.a as usize, ins.b as usize);
            v[i] = match ins.op {
                TOp::Const => ins.k,
                TOp::Var => x[a],
                TOp::PowK => pow(v[a], ins.k),
                TOp::CPow => pow(ins.k, v[a]),
                TOp::Op(op) => match op {
                    Op::Sum => self.args[a..a + b].iter().map(|&s| v[s as usize]).sum(),
                    Op::Min | Op::Max => {
                        let list = &self.args[a..a + b];
                        let mut best = list[0];
                        for &s in &list[1..] {
                            let better = if op == Op::Min {
                                v[s as usize] < v[best as usize]
                            } else {
                                v[s as usize] > v[best as usize]
                            };
                            if better {
                                best = s;
                            }
                        }
                        sel[i] = best;
                        v[best as usize]
                    }
                    Op::If | Op::ImpElse => {
                        let s = if v[a] != 0.0 { ins.b } else { ins.c };
                        sel[i] = s;
                        v[s as usize]
                    }
                    Op::Count => self.args[a..a + b]
                        .iter()
                        .filter(|&&s| v[s as usize] != 0.0)
                        .count() as f64,
                    Op::NumberOf => {
                        let list = &self.args[a..a + b];
                        let t = v[list[0] as usize];
                        list[1..].iter().filter(|&&s| v[s as usize] == t).count() as f64
                    }
                    Op::AndList => {
                        let all = self.args[a..a + b].iter().all(|&s| v[s as usize] != 0.0);
                        all as u8 as f64
                    }
                    Op::OrList => {
                        let any = self.args[a..a + b].iter().any(|&s| v[s as usize] != 0.0);
                        any as u8 as f64
                    }
                    Op::AllDiff | Op::SomeSame => {
                        let list = &self.args[a..a + b];
                        let mut same = false;
                        for (p, &s) in list.iter().enumerate() {
                            for &t in &list[p + 1..] {
                                same |= v[s as usize] == v[t as usize];
                            }
                        }
                        (same == (op == Op::SomeSame)) as u8 as f64
                    }
                    _ => op.eval2(v[a], v[b]),
                },
            };
        }
        v[code.len() - 1]
    }

    /// Reverse sweep after [`Tape::forward`]: local gradient into `self.g[..nv]`.
    pub fn reverse(&mut self, e: usize) {
        let el = self.elems[e];
        let code = &self.code[el.start as usize..(el.start + el.len) as usize];
        let len = code.len();
        let (v, adj) = (&self.v, &mut self.adj);
        adj[..len].fill(0.0);
        adj[len - 1] = 1.0;
        self.g[..el.nv as usize].fill(0.0);
        for i in (0..len).rev() {
            let ai = adj[i];
            if ai == 0.0 {
                continue;
            }
            let ins = &code[i];
            let (a, b) = (ins.a as usize, ins.b as usize);
            match (kind(ins.op), ins.op) {
                (Kind::Leaf, TOp::Var) => self.g[b] += ai,
                (Kind::Leaf, _) | (Kind::Constant, _) => {}
                (Kind::Unary, TOp::PowK) => adj[a] += ai * powk_d(v[a], ins.k).0,
                (Kind::Unary, TOp::CPow) => adj[a] += ai * v[i] * ins.k.ln(),
                (Kind::Unary, TOp::Op(op)) => adj[a] += ai * unary_d(op, v[a], v[i]).0,
                (Kind::Binary, TOp::Op(op)) => {
                    let d = binary_d(op, v[a], v[b], v[i]);
                    adj[a] += ai * d[0];
                    adj[b] += ai * d[1];
                }
                (Kind::Sum, _) => {
                    for &s in &self.args[a..a + b] {
                        adj[s as usize] += ai;
                    }
                }
                (Kind::Select, _) => adj[self.sel[i] as usize] += ai,
                _ => {}
            }
        }
    }

    /// Sparsity of the element Hessian `∇²φₑ` (local variables, symmetric, row-major
    /// `nv × nv` into `out`). With `dep(v)` the variables a tape value depends on (empty
    /// through piecewise-constant operators), `∇²φ = Σᵢ v̄ᵢ Σ_{a,b} ∂²opᵢ/∂vₐ∂v_b ∇vₐ∇v_bᵀ`, so
    /// the pattern is the union over instructions of `dep(a) × dep(b)` for the operand pairs
    /// with a nonzero second partial: `a×b` for products, `a×b ∪ b×b` for quotients, all
    /// pairs for other nonlinear operators, nothing for sums and selections.
    pub fn hessian_pattern(&self, e: usize, out: &mut Vec<bool>) {
        let el = self.elems[e];
        let code = &self.code[el.start as usize..(el.start + el.len) as usize];
        let nv = el.nv as usize;
        out.clear();
        out.resize(nv * nv, false);
        let words = nv.div_ceil(64).max(1);
        let mut dep = vec![0u64; code.len() * words];
        let mark = |out: &mut Vec<bool>, dep: &[u64], a: usize, b: usize| {
            let (da, db) = (
                &dep[a * words..(a + 1) * words],
                &dep[b * words..(b + 1) * words],
            );
            for p in 0..nv {
                if da[p / 64] >> (p % 64) & 1 == 1 {
                    for q in 0..nv {
                        if db[q / 64] >> (q % 64) & 1 == 1 {
                            out[p * nv + q] = true;
                            out[q * nv + p] = true;
                        }
                    }
                }
            }
        };
        for (i, ins) in code.iter().enumerate() {
            let (a, b) = (ins.a as usize, ins.b as usize);
            let union = |dep: &mut [u64], src: usize| {
                for w in 0..words {
                    dep[i * words + w] |= dep[src * words + w];
                }
            };
            match (kind(ins.op), ins.op) {
                (Kind::Leaf, TOp::Var) => dep[i * words + b / 64] |= 1 << (b % 64),
                (Kind::Leaf, _) | (Kind::Constant, _) => {}
                (Kind::Unary, op) => {
                    union(&mut dep, a);
                    if op != TOp::Op(Op::Neg) {
                        mark(out, &dep, a, a);
                    }
                }
                (Kind::Binary, TOp::Op(op)) => {
                    union(&mut dep, a);
                    union(&mut dep, b);
                    match op {
                        Op::Plus | Op::Minus | Op::Less | Op::Rem => {}
                        Op::Mult => mark(out, &dep, a, b),
                        Op::Div => {
                            mark(out, &dep, a, b);
                            mark(out, &dep, b, b);
                        }
                        _ => mark(out, &dep, i, i),
                    }
                }
                (Kind::Sum, _) => {
                    for &s in &self.args[a..a + b] {
                        union(&mut dep, s as usize);
                    }
                }
                (Kind::Select, _) => match ins.op {
                    TOp::Op(Op::Min) | TOp::Op(Op::Max) => {
                        for &s in &self.args[a..a + b] {
                            union(&mut dep, s as usize);
                        }
                    }
                    _ => {
                        union(&mut dep, b);
                        union(&mut dep, ins.c as usize);
                    }
                },
                _ => {}
            }
        }
    }

    /// After [`Tape::forward`]: element Hessian column by column. For every local variable
    /// `l` in `seeds`, `sink(l, column)` receives `∇²φ · e_l` indexed by local variable.
    pub fn hessian_columns(
        &mut self,
        e: usize,
        seeds: &[u32],
        mut sink: impl FnMut(usize, &[f64]),
    ) {
        let el = self.elems[e];
        let code = &self.code[el.start as usize..(el.start + el.len) as usize];
        let len = code.len();
        let nv = el.nv as usize;
        // Partial derivatives once.
        {
            let (v, d) = (&self.v, &mut self.d);
            for (i, ins) in code.iter().enumerate() {
                let (a, b) = (ins.a as usize, ins.b as usize);
                d[i] = match (kind(ins.op), ins.op) {
                    (Kind::Unary, TOp::PowK) => {
                        let (p, q) = powk_d(v[a], ins.k);
                        [p, 0.0, q, 0.0, 0.0]
                    }
                    (Kind::Unary, TOp::CPow) => {
                        let l = ins.k.ln();
                        [v[i] * l, 0.0, v[i] * l * l, 0.0, 0.0]
                    }
                    (Kind::Unary, TOp::Op(op)) => {
                        let (p, q) = unary_d(op, v[a], v[i]);
                        [p, 0.0, q, 0.0, 0.0]
                    }
                    (Kind::Binary, TOp::Op(op)) => binary_d(op, v[a], v[b], v[i]),
                    _ => [0.0; 5],
                };
            }
        }
        // First-order adjoints.
        self.reverse(e);
        let code = &self.code[el.start as usize..(el.start + el.len) as usize];
        let (d, adj, tan, adt, sel) = (&self.d, &self.adj, &mut self.tan, &mut self.adt, &self.sel);
        for &l in seeds {
            let l = l as usize;
            // Tangent forward with seed e_l.
            for (i, ins) in code.iter().enumerate() {
                let (a, b) = (ins.a as usize, ins.b as usize);
                tan[i] = match kind(ins.op) {
                    Kind::Leaf => {
                        if ins.op == TOp::Var && b == l {
                            1.0
                        } else {
                            0.0
                        }
                    }
                    Kind::Constant => 0.0,
                    Kind::Unary => d[i][0] * tan[a],
                    Kind::Binary => d[i][0] * tan[a] + d[i][1] * tan[b],
                    Kind::Sum => self.args[a..a + b].iter().map(|&s| tan[s as usize]).sum(),
                    Kind::Select => tan[sel[i] as usize],
                };
            }
            // Second-order reverse.
            adt[..len].fill(0.0);
            self.hcol[..nv].fill(0.0);
            for i in (0..len).rev() {
                let (ai, ti) = (adj[i], adt[i]);
                let ins = &code[i];
                let (a, b) = (ins.a as usize, ins.b as usize);
                match kind(ins.op) {
                    Kind::Leaf => {
                        if ins.op == TOp::Var {
                            self.hcol[b] += ti;
                        }
                    }
                    Kind::Constant => {}
                    Kind::Unary => adt[a] += d[i][0] * ti + ai * d[i][2] * tan[a],
                    Kind::Binary => {
                        let di = d[i];
                        adt[a] += di[0] * ti + ai * (di[2] * tan[a] + di[3] * tan[b]);
                        adt[b] += di[1] * ti + ai * (di[3] * tan[a] + di[4] * tan[b]);
                    }
                    Kind::Sum => {
                        if ti != 0.0 {
                            for &s in &self.args[a..a + b] {
                                adt[s as usize] += ti;
                            }
                        }
                    }
                    Kind::Select => adt[sel[i] as usize] += ti,
                }
            }
            sink(l, &self.hcol[..nv]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nl::expr::Op;

    /// Element `op(x0, x1)` (or `op(x0)`) with values and derivatives checked against
    /// central differences of the tape itself.
    fn check(arena: &mut Arena, root: ExprId, x: &[f64]) {
        let mut t = Tape::default();
        let (mut m, mut l) = (HashMap::new(), HashMap::new());
        let e = t.compile(arena, root, 1.0, &mut m, &mut l);
        let vars: Vec<usize> = t.elem_vars(e).iter().map(|&j| j as usize).collect();
        t.forward(e, x);
        t.reverse(e);
        let g = t.g[..vars.len()].to_vec();
        let mut h = vec![vec![0.0; vars.len()]; vars.len()];
        t.forward(e, x);
        let seeds: Vec<u32> = (0..vars.len() as u32).collect();
        t.hessian_columns(e, &seeds, |l, col| h[l] = col.to_vec());
        let mut pat = Vec::new();
        t.hessian_pattern(e, &mut pat);
        let nv = vars.len();
        for p in 0..nv {
            for q in 0..nv {
                assert!(
                    pat[p * nv + q] || h[p][q] == 0.0,
                    "pattern misses ({p},{q})"
                );
            }
        }
        for (p, &j) in vars.iter().enumerate() {
            let s = 1e-6 * x[j].abs().max(1.0);
            let mut xp = x.to_vec();
            xp[j] += s;
            let fp = t.forward(e, &xp);
            t.reverse(e);
            let gp = t.g[..vars.len()].to_vec();
            xp[j] -= 2.0 * s;
            let fm = t.forward(e, &xp);
            t.reverse(e);
            let gm = t.g[..vars.len()].to_vec();
            let fd = (fp - fm) / (2.0 * s);
            assert!(
                (fd - g[p]).abs() <= 1e-6 * (1.0 + fd.abs()),
                "grad {p}: {} vs {fd}",
                g[p]
            );
            for q in 0..vars.len() {
                let fd = (gp[q] - gm[q]) / (2.0 * s);
                assert!(
                    (fd - h[p][q]).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "hess ({q},{p}): {} vs {fd}",
                    h[p][q]
                );
            }
        }
    }

    #[test]
    fn every_differentiable_operator_matches_finite_differences() {
        use Op::*;
        let unary = [
            Abs, Neg, Tanh, Tan, Sqrt, Sinh, Sin, Log10, Log, Exp, Cosh, Cos, Atanh, Atan, Asinh,
            Asin, Acosh, Acos, Pow2,
        ];
        for op in unary {
            let mut ar = Arena::default();
            let x = ar.push(Node::Var(0));
            let y = ar.push(Node::Var(1));
            let xy = ar.push(Node::Binary(Mult, x, y));
            let r = ar.push(Node::Unary(op, xy));
            let pt = if op == Acosh { [1.7, 1.3] } else { [0.7, 0.6] };
            check(&mut ar, r, &pt);
        }
        for op in [Plus, Minus, Mult, Div, Pow, Atan2, Less, Rem] {
            let mut ar = Arena::default();
            let x = ar.push(Node::Var(0));
            let y = ar.push(Node::Var(1));
            let sx = ar.push(Node::Unary(Sin, x));
            let r = ar.push(Node::Binary(op, sx, y));
            let sq = ar.push(Node::Binary(Mult, r, r));
            check(&mut ar, sq, &[0.9, 1.3]);
        }
        // x^3, 2^x, min/max/if, sums with shared subexpressions.
        let mut ar = Arena::default();
        let x = ar.push(Node::Var(0));
        let y = ar.push(Node::Var(1));
        let c3 = ar.push(Node::Num(3.0));
        let c2 = ar.push(Node::Num(2.0));
        let p = ar.push(Node::Binary(Pow, x, c3));
        let q = ar.push(Node::Binary(CPow, c2, y));
        let pq = ar.push(Node::Binary(Mult, p, q));
        let mx = ar.push_nary(Max, &[p, q, pq]);
        let mn = ar.push_nary(Min, &[p, q]);
        let cmp = ar.push(Node::Binary(Lt, x, y));
        let ite = ar.push(Node::Ternary(If, cmp, mx, mn));
        let s = ar.push_nary(Sum, &[ite, pq, pq, mn]);
        check(&mut ar, s, &[0.8, 1.1]);
        check(&mut ar, s, &[1.8, 1.1]);
    }

    #[test]
    fn logical_and_counting_operators_follow_ampl_semantics() {
        use Op::*;
        let mut ar = Arena::default();
        let x = ar.push(Node::Var(0));
        let y = ar.push(Node::Var(1));
        let one = ar.push(Node::Num(1.0));
        let lt = ar.push(Node::Binary(Lt, x, y));
        let ge = ar.push(Node::Binary(Ge, x, one));
        let and = ar.push(Node::Binary(And, lt, ge));
        let or = ar.push(Node::Binary(Or, lt, ge));
        let not = ar.push(Node::Unary(Not, lt));
        let count = ar.push_nary(Count, &[lt, ge, and, or, not]);
        let nof = ar.push_nary(NumberOf, &[one, lt, ge, one]);
        let ad = ar.push_nary(AllDiff, &[x, y, one]);
        let ss = ar.push_nary(SomeSame, &[x, y, one]);
        let al = ar.push_nary(AndList, &[lt, ge]);
        let ol = ar.push_nary(OrList, &[lt, not]);
        let ite = ar.push(Node::Ternary(If, and, x, y));
        let cases = [
            (count, [2.0, 3.0], 4.0), // lt, ge, and, or true; not false
            (count, [0.5, 3.0], 2.0), // lt, or
            (nof, [2.0, 3.0], 3.0),
            (ad, [2.0, 3.0], 1.0),
            (ad, [1.0, 3.0], 0.0),
            (ss, [1.0, 3.0], 1.0),
            (al, [2.0, 3.0], 1.0),
            (al, [0.5, 3.0], 0.0),
            (ol, [4.0, 3.0], 1.0),
            (ite, [2.0, 3.0], 2.0),
            (ite, [0.5, 3.0], 3.0),
        ];
        for (root, pt, want) in cases {
            let mut t = Tape::default();
            let (mut m, mut l) = (HashMap::new(), HashMap::new());
            let e = t.compile(&ar, root, 1.0, &mut m, &mut l);
            assert_eq!(t.forward(e, &pt), want, "node {root} at {pt:?}");
        }
    }

    #[test]
    fn split_finds_linear_terms_and_elements() {
        let mut ar = Arena::default();
        let x = ar.push(Node::Var(0));
        let y = ar.push(Node::Var(1));
        let c = ar.push(Node::Num(4.0));
        let sx = ar.push(Node::Unary(Op::Sin, x));
        let t = ar.push(Node::Binary(Op::Mult, c, sx));
        let d = ar.push(Node::Binary(Op::Div, y, c));
        let m = ar.push(Node::Binary(Op::Minus, t, d));
        let s = ar.push_nary(Op::Sum, &[m, c]);
        let (k, lin, el) = split(&ar, s);
        assert_eq!(k, 4.0);
        assert_eq!(lin, vec![(1, -0.25)]);
        assert_eq!(el, vec![(sx, 4.0)]);
    }
}
