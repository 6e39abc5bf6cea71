//! The hash-consed expression DAG with simplification on construction and symbolic
//! differentiation (formulas in [`super`]).

use std::collections::HashMap;

/// A node of a [`Graph`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(pub u32);

/// Functions of one argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fun {
    /// `−a`.
    Neg,
    /// `sin a`.
    Sin,
    /// `cos a`.
    Cos,
    /// `tan a`.
    Tan,
    /// `exp a`.
    Exp,
    /// `ln a`, the natural logarithm.
    Log,
    /// `√a`.
    Sqrt,
}

impl Fun {
    /// The function named `name` in expressions (`log` is the natural logarithm).
    pub fn by_name(name: &str) -> Option<Fun> {
        Some(match name {
            "sin" => Fun::Sin,
            "cos" => Fun::Cos,
            "tan" => Fun::Tan,
            "exp" => Fun::Exp,
            "log" => Fun::Log,
            "sqrt" => Fun::Sqrt,
            _ => return None,
        })
    }

    /// The function's value at `a` (IEEE semantics: `ln` of a negative number is NaN).
    pub fn eval(self, a: f64) -> f64 {
        match self {
            Fun::Neg => -a,
            Fun::Sin => a.sin(),
            Fun::Cos => a.cos(),
            Fun::Tan => a.tan(),
            Fun::Exp => a.exp(),
            Fun::Log => a.ln(),
            Fun::Sqrt => a.sqrt(),
        }
    }
}

/// Operators of two arguments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bin {
    /// `a + b`.
    Add,
    /// `a − b`.
    Sub,
    /// `a · b`.
    Mul,
    /// `a / b`.
    Div,
    /// `aᵇ` for a non-constant or non-integer exponent.
    Pow,
}

impl Bin {
    /// The operator's value at `(a, b)` (IEEE semantics, `powf` for `Pow`).
    pub fn eval(self, a: f64, b: f64) -> f64 {
        match self {
            Bin::Add => a + b,
            Bin::Sub => a - b,
            Bin::Mul => a * b,
            Bin::Div => a / b,
            Bin::Pow => a.powf(b),
        }
    }
}

/// One node. Constants are stored by their bit pattern so that nodes hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, by the bits of its `f64` value (`0.0` and `−0.0` are one node).
    Const(u64),
    /// Input slot `i` (a coordinate, a velocity or a parameter; the caller decides).
    Input(u32),
    /// `f(a)`.
    Unary(Fun, Id),
    /// `a op b`.
    Binary(Bin, Id, Id),
    /// `aⁿ` for an integer constant `n ∉ {0, 1}`.
    PowI(Id, i32),
}

/// A hash-consed expression DAG over numbered inputs.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, Id>,
    /// Memoized derivatives: `(node, input) → d node / d input`.
    derivs: HashMap<(Id, u32), Id>,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of distinct nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the graph has no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node `id` stands for (panics on an `Id` of another graph).
    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.0 as usize]
    }

    fn intern(&mut self, n: Node) -> Id {
        if let Some(&id) = self.index.get(&n) {
            return id;
        }
        let id = Id(self.nodes.len() as u32);
        self.nodes.push(n);
        self.index.insert(n, id);
        id
    }

    /// The constant `v` (NaN and ±∞ are kept as written; callers validate).
    pub fn constant(&mut self, v: f64) -> Id {
        // one zero: -0.0 and 0.0 are the same node
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v.to_bits()))
    }

    /// Input slot `i`.
    pub fn input(&mut self, i: u32) -> Id {
        self.intern(Node::Input(i))
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    fn is(&self, id: Id, v: f64) -> bool {
        self.as_const(id) == Some(v)
    }

    /// `f(a)`, folded when `a` is constant and `−(−a) = a`.
    pub fn unary(&mut self, f: Fun, a: Id) -> Id {
        if let Some(x) = self.as_const(a) {
            return self.constant(f.eval(x));
        }
        if f == Fun::Neg {
            if let Node::Unary(Fun::Neg, inner) = self.node(a) {
                return inner;
            }
        }
        self.intern(Node::Unary(f, a))
    }

    /// `−a`.
    pub fn neg(&mut self, a: Id) -> Id {
        self.unary(Fun::Neg, a)
    }

    /// `a + b`, simplified (see [`Graph::binary`]).
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        self.binary(Bin::Add, a, b)
    }

    /// `a − b`, simplified (see [`Graph::binary`]).
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        self.binary(Bin::Sub, a, b)
    }

    /// `a · b`, simplified (see [`Graph::binary`]).
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        self.binary(Bin::Mul, a, b)
    }

    /// `a / b`, simplified (see [`Graph::binary`]).
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        self.binary(Bin::Div, a, b)
    }

    /// `a op b`: constants folded and the identities of the module docs applied (`x+0`, `x·1`,
    /// `x·0`, `x−x`, `a + (−b) = a − b`, …); commutative operands put in a canonical order so
    /// that `a + b` and `b + a` are one node.
    pub fn binary(&mut self, op: Bin, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(op.eval(x, y));
        }
        match op {
            Bin::Add => {
                if self.is(a, 0.0) {
                    return b;
                }
                if self.is(b, 0.0) {
                    return a;
                }
                if let Node::Unary(Fun::Neg, nb) = self.node(b) {
                    return self.sub(a, nb);
                }
                if let Node::Unary(Fun::Neg, na) = self.node(a) {
                    return self.sub(b, na);
                }
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                self.intern(Node::Binary(Bin::Add, a, b))
            }
            Bin::Sub => {
                if self.is(b, 0.0) {
                    return a;
                }
                if self.is(a, 0.0) {
                    return self.neg(b);
                }
                if a == b {
                    return self.constant(0.0);
                }
                if let Node::Unary(Fun::Neg, nb) = self.node(b) {
                    return self.add(a, nb);
                }
                self.intern(Node::Binary(Bin::Sub, a, b))
            }
            Bin::Mul => {
                if self.is(a, 0.0) || self.is(b, 0.0) {
                    return self.constant(0.0);
                }
                if self.is(a, 1.0) {
                    return b;
                }
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(a, -1.0) {
                    return self.neg(b);
                }
                if self.is(b, -1.0) {
                    return self.neg(a);
                }
                // pull signs out: (−x)·y = −(x·y)
                if let Node::Unary(Fun::Neg, na) = self.node(a) {
                    let p = self.mul(na, b);
                    return self.neg(p);
                }
                if let Node::Unary(Fun::Neg, nb) = self.node(b) {
                    let p = self.mul(a, nb);
                    return self.neg(p);
                }
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                self.intern(Node::Binary(Bin::Mul, a, b))
            }
            Bin::Div => {
                if self.is(a, 0.0) {
                    return self.constant(0.0);
                }
                if self.is(b, 1.0) {
                    return a;
                }
                if self.is(b, -1.0) {
                    return self.neg(a);
                }
                if a == b {
                    return self.constant(1.0);
                }
                self.intern(Node::Binary(Bin::Div, a, b))
            }
            Bin::Pow => {
                if let Some(e) = self.as_const(b) {
                    if e == e.trunc() && e.abs() <= 64.0 {
                        return self.powi(a, e as i32);
                    }
                    if e == 0.5 {
                        return self.unary(Fun::Sqrt, a);
                    }
                }
                if self.is(a, 1.0) {
                    return a;
                }
                self.intern(Node::Binary(Bin::Pow, a, b))
            }
        }
    }

    /// `aⁿ` for an integer `n`.
    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if let Some(x) = self.as_const(a) {
            return self.constant(x.powi(n));
        }
        match n {
            0 => self.constant(1.0),
            1 => a,
            -1 => {
                let one = self.constant(1.0);
                self.div(one, a)
            }
            _ => {
                if let Node::PowI(inner, m) = self.node(a) {
                    if let Some(k) = m.checked_mul(n) {
                        return self.powi(inner, k);
                    }
                }
                self.intern(Node::PowI(a, n))
            }
        }
    }

    /// Whether `id` depends on input `i`.
    pub fn depends_on(&self, id: Id, i: u32) -> bool {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack = vec![id];
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut seen[n.0 as usize], true) {
                continue;
            }
            match self.node(n) {
                Node::Const(_) => {}
                Node::Input(j) => {
                    if j == i {
                        return true;
                    }
                }
                Node::Unary(_, a) | Node::PowI(a, _) => stack.push(a),
                Node::Binary(_, a, b) => {
                    stack.push(a);
                    stack.push(b);
                }
            }
        }
        false
    }

    /// The inputs `id` depends on, ascending.
    pub fn inputs_of(&self, id: Id) -> Vec<u32> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack = vec![id];
        let mut out = Vec::new();
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut seen[n.0 as usize], true) {
                continue;
            }
            match self.node(n) {
                Node::Const(_) => {}
                Node::Input(j) => out.push(j),
                Node::Unary(_, a) | Node::PowI(a, _) => stack.push(a),
                Node::Binary(_, a, b) => {
                    stack.push(a);
                    stack.push(b);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// `∂ id / ∂ input i`, symbolically (memoized; shares nodes with the original).
    pub fn diff(&mut self, id: Id, i: u32) -> Id {
        if let Some(&d) = self.derivs.get(&(id, i)) {
            return d;
        }
        // Iterative post-order so that deep expressions cannot overflow the stack.
        let mut stack = vec![(id, false)];
        while let Some((n, expanded)) = stack.pop() {
            if self.derivs.contains_key(&(n, i)) {
                continue;
            }
            let children: Vec<Id> = match self.node(n) {
                Node::Const(_) | Node::Input(_) => Vec::new(),
                Node::Unary(_, a) | Node::PowI(a, _) => vec![a],
                Node::Binary(_, a, b) => vec![a, b],
            };
            let pending: Vec<Id> = children
                .iter()
                .copied()
                .filter(|c| !self.derivs.contains_key(&(*c, i)))
                .collect();
            if !expanded && !pending.is_empty() {
                stack.push((n, true));
                for c in pending {
                    stack.push((c, false));
                }
                continue;
            }
            let d = self.diff_node(n, i);
            self.derivs.insert((n, i), d);
        }
        self.derivs[&(id, i)]
    }

    /// The derivative of `n` from its children's (already memoized) derivatives.
    fn diff_node(&mut self, n: Id, i: u32) -> Id {
        let d = |g: &Graph, c: Id| g.derivs[&(c, i)];
        match self.node(n) {
            Node::Const(_) => self.constant(0.0),
            Node::Input(j) => self.constant(if j == i { 1.0 } else { 0.0 }),
            Node::Unary(f, a) => {
                let da = d(self, a);
                if self.is(da, 0.0) {
                    return da;
                }
                let outer = match f {
                    Fun::Neg => return self.neg(da),
                    Fun::Sin => self.unary(Fun::Cos, a),
                    Fun::Cos => {
                        let s = self.unary(Fun::Sin, a);
                        self.neg(s)
                    }
                    Fun::Tan => {
                        let t2 = self.powi(n, 2);
                        let one = self.constant(1.0);
                        self.add(one, t2)
                    }
                    Fun::Exp => n,
                    Fun::Log => return self.div(da, a),
                    Fun::Sqrt => {
                        let two = self.constant(2.0);
                        let den = self.mul(two, n);
                        return self.div(da, den);
                    }
                };
                self.mul(outer, da)
            }
            Node::PowI(a, k) => {
                let da = d(self, a);
                if self.is(da, 0.0) {
                    return da;
                }
                let p = self.powi(a, k - 1);
                let kc = self.constant(k as f64);
                let outer = self.mul(kc, p);
                self.mul(outer, da)
            }
            Node::Binary(op, a, b) => {
                let (da, db) = (d(self, a), d(self, b));
                match op {
                    Bin::Add => self.add(da, db),
                    Bin::Sub => self.sub(da, db),
                    Bin::Mul => {
                        let x = self.mul(da, b);
                        let y = self.mul(a, db);
                        self.add(x, y)
                    }
                    Bin::Div => {
                        // (da − (a/b)·db) / b
                        let t = self.mul(n, db);
                        let num = self.sub(da, t);
                        self.div(num, b)
                    }
                    Bin::Pow => {
                        // aᵇ (db ln a + b da / a)
                        let ln = self.unary(Fun::Log, a);
                        let x = self.mul(db, ln);
                        let ba = self.div(b, a);
                        let y = self.mul(ba, da);
                        let s = self.add(x, y);
                        self.mul(n, s)
                    }
                }
            }
        }
    }

    /// Evaluate `id` at `inputs` directly (for checks and one-off values; compiled
    /// [`super::Tape`]s are the fast path). Iterative, so any depth is fine; time and memory
    /// are linear in the nodes `id` reaches.
    pub fn eval(&self, id: Id, inputs: &[f64]) -> f64 {
        let mut memo: HashMap<Id, f64> = HashMap::new();
        // post-order: a node is evaluated once its operands are in `memo`
        let mut stack = vec![id];
        while let Some(&n) = stack.last() {
            if memo.contains_key(&n) {
                stack.pop();
                continue;
            }
            let value = |x: Id| memo.get(&x).copied();
            let v = match self.node(n) {
                Node::Const(b) => Some(f64::from_bits(b)),
                Node::Input(i) => Some(inputs[i as usize]),
                Node::Unary(f, a) => value(a).map(|x| f.eval(x)),
                Node::PowI(a, k) => value(a).map(|x| x.powi(k)),
                Node::Binary(op, a, b) => match (value(a), value(b)) {
                    (Some(x), Some(y)) => Some(op.eval(x, y)),
                    (x, y) => {
                        if y.is_none() {
                            stack.push(b);
                        }
                        if x.is_none() {
                            stack.push(a);
                        }
                        None
                    }
                },
            };
            match v {
                Some(v) => {
                    memo.insert(n, v);
                    stack.pop();
                }
                None => {
                    if let Node::Unary(_, a) | Node::PowI(a, _) = self.node(n) {
                        stack.push(a);
                    }
                }
            }
        }
        memo[&id]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_subexpressions_are_one_node() {
        let mut g = Graph::new();
        let (x, y) = (g.input(0), g.input(1));
        let a = g.mul(x, y);
        let b = g.mul(y, x);
        assert_eq!(a, b);
        let s1 = g.unary(Fun::Sin, a);
        let s2 = g.unary(Fun::Sin, b);
        assert_eq!(s1, s2);
    }

    #[test]
    fn identities_simplify() {
        let mut g = Graph::new();
        let x = g.input(0);
        let (zero, one) = (g.constant(0.0), g.constant(1.0));
        assert_eq!(g.add(x, zero), x);
        assert_eq!(g.mul(one, x), x);
        assert_eq!(g.mul(x, zero), zero);
        assert_eq!(g.sub(x, x), zero);
        let n = g.neg(x);
        assert_eq!(g.neg(n), x);
        let two = g.constant(2.0);
        let p = g.binary(Bin::Pow, x, two);
        assert_eq!(g.node(p), Node::PowI(x, 2));
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let mut g = Graph::new();
        let (x, y) = (g.input(0), g.input(1));
        // f = sin(x y) + x^3 / y − sqrt(exp(x) + y^2) + tan(x)·log(y) + x^y
        let xy = g.mul(x, y);
        let s = g.unary(Fun::Sin, xy);
        let x3 = g.powi(x, 3);
        let q = g.div(x3, y);
        let ex = g.unary(Fun::Exp, x);
        let y2 = g.powi(y, 2);
        let e = g.add(ex, y2);
        let r = g.unary(Fun::Sqrt, e);
        let t = g.unary(Fun::Tan, x);
        let l = g.unary(Fun::Log, y);
        let tl = g.mul(t, l);
        let pw = g.binary(Bin::Pow, x, y);
        let f1 = g.add(s, q);
        let f2 = g.sub(f1, r);
        let f3 = g.add(f2, tl);
        let f = g.add(f3, pw);
        let at = [0.7, 1.3];
        for i in 0..2u32 {
            let d = g.diff(f, i);
            let h = 1e-6;
            let (mut p, mut m) = (at, at);
            p[i as usize] += h;
            m[i as usize] -= h;
            let fd = (g.eval(f, &p) - g.eval(f, &m)) / (2.0 * h);
            let exact = g.eval(d, &at);
            assert!((fd - exact).abs() < 1e-7, "d/dx{i}: {exact} vs {fd}");
            // second derivatives too
            for j in 0..2u32 {
                let dd = g.diff(d, j);
                let (mut p, mut m) = (at, at);
                p[j as usize] += h;
                m[j as usize] -= h;
                let fd2 = (g.eval(d, &p) - g.eval(d, &m)) / (2.0 * h);
                assert!((fd2 - g.eval(dd, &at)).abs() < 1e-6);
            }
        }
        let d31 = g.diff(x3, 1);
        assert!(!g.depends_on(d31, 0));
        assert_eq!(g.inputs_of(f), vec![0, 1]);
    }
}
