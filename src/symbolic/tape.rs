//! Compiled straight-line evaluation of graph nodes.
//!
//! [`Tape::compile`] orders the nodes the outputs need (post-order, each node once), fuses
//! `sin a` / `cos a` pairs into one `sin_cos`, folds constant operands into the instruction
//! (`a + k`, `k·a`, `k − a`, `k / a`, `a / k`) and allocates registers by liveness: inputs sit
//! in registers `0..n_inputs`, every other value gets a register that is reused once its last
//! reader has run. Evaluation is one pass over the instructions over any [`Real`] scalar, on a
//! stack register file for up to [`STACK_REGISTERS`] registers (no allocation).

use std::collections::HashMap;

use super::graph::{Bin, Fun, Graph, Id, Node};
use crate::ad::Real;

/// Register files up to this size live on the stack.
pub const STACK_REGISTERS: usize = 256;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Code {
    Const,
    Neg,
    Sin,
    Cos,
    /// `dst = sin a`, `b = cos a` (`b` is the second destination).
    SinCos,
    Tan,
    Exp,
    Log,
    Sqrt,
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    PowI,
    AddK,
    MulK,
    /// `k − a`
    KSub,
    /// `k / a`
    KDiv,
}

#[derive(Debug, Clone, Copy)]
struct Instr {
    code: Code,
    dst: u32,
    a: u32,
    b: u32,
    k: f64,
}

/// Where an output's value comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Out {
    Reg(u32),
    Const(f64),
}

/// A compiled program computing a list of outputs from `n_inputs` inputs.
#[derive(Debug, Clone)]
pub struct Tape {
    n_inputs: usize,
    n_regs: usize,
    code: Vec<Instr>,
    outputs: Vec<Out>,
}

impl Tape {
    /// Compile `outputs` of `g`; inputs `0..n_inputs` (every input node of the outputs must
    /// be below `n_inputs`).
    pub fn compile(g: &Graph, outputs: &[Id], n_inputs: usize) -> Tape {
        // Post-order of the needed non-constant, non-input nodes.
        let mut order: Vec<Id> = Vec::new();
        let mut state: HashMap<Id, u8> = HashMap::new(); // 1 = open, 2 = done
        for &root in outputs {
            let mut stack = vec![root];
            while let Some(&n) = stack.last() {
                match state.get(&n) {
                    Some(2) => {
                        stack.pop();
                        continue;
                    }
                    Some(1) => {
                        stack.pop();
                        state.insert(n, 2);
                        if !matches!(g.node(n), Node::Const(_) | Node::Input(_)) {
                            order.push(n);
                        }
                        continue;
                    }
                    _ => {}
                }
                state.insert(n, 1);
                match g.node(n) {
                    Node::Const(_) => {}
                    Node::Input(i) => assert!((i as usize) < n_inputs, "input {i} out of range"),
                    Node::Unary(_, a) | Node::PowI(a, _) => stack.push(a),
                    Node::Binary(_, a, b) => {
                        stack.push(b);
                        stack.push(a);
                    }
                }
            }
        }
        // sin/cos pairs of one argument: computed together where the first of the two is.
        let mut partner: HashMap<Id, Id> = HashMap::new();
        {
            let mut first_trig: HashMap<(Id, bool), Id> = HashMap::new();
            for &n in &order {
                if let Node::Unary(f @ (Fun::Sin | Fun::Cos), a) = g.node(n) {
                    let is_sin = f == Fun::Sin;
                    if let Some(&o) = first_trig.get(&(a, !is_sin)) {
                        if !partner.contains_key(&o) {
                            partner.insert(o, n);
                            partner.insert(n, o);
                        }
                    } else {
                        first_trig.entry((a, is_sin)).or_insert(n);
                    }
                }
            }
        }
        // the second of each pair has no instruction of its own
        let position: HashMap<Id, usize> = order.iter().enumerate().map(|(k, &n)| (n, k)).collect();
        let seconds: std::collections::HashSet<Id> = order
            .iter()
            .enumerate()
            .filter_map(|(pos, &n)| {
                let o = *partner.get(&n)?;
                let opos = *position.get(&o)?;
                (opos < pos).then_some(n)
            })
            .collect();
        let order: Vec<Id> = order.into_iter().filter(|n| !seconds.contains(n)).collect();
        // operand lists (constants folded into instructions are not operands)
        let operands = |n: Id| -> Vec<Id> {
            let keep = |x: Id| g.as_const(x).is_none();
            match g.node(n) {
                Node::Unary(_, a) | Node::PowI(a, _) => {
                    [a].into_iter().filter(|x| keep(*x)).collect()
                }
                Node::Binary(_, a, b) => [a, b].into_iter().filter(|x| keep(*x)).collect(),
                _ => Vec::new(),
            }
        };
        // last use (instruction position) of every value; outputs live to the end
        let mut last_use: HashMap<Id, usize> = HashMap::new();
        for (pos, &n) in order.iter().enumerate() {
            for a in operands(n) {
                last_use.insert(a, pos);
            }
        }
        for &o in outputs {
            last_use.insert(o, usize::MAX);
        }
        let mut reg: HashMap<Id, u32> = HashMap::new();
        // free registers, and whether each register is in `free` (an O(1) membership test:
        // a long program has many free registers at once)
        let mut free: Vec<u32> = Vec::new();
        let mut is_free: Vec<bool> = vec![false; n_inputs];
        let mut n_regs = n_inputs as u32;
        let mut alloc = |free: &mut Vec<u32>, is_free: &mut Vec<bool>| -> u32 {
            match free.pop() {
                Some(r) => {
                    is_free[r as usize] = false;
                    r
                }
                None => {
                    n_regs += 1;
                    is_free.push(false);
                    n_regs - 1
                }
            }
        };
        let mut code = Vec::with_capacity(order.len());
        let operand_reg = |reg: &HashMap<Id, u32>, x: Id| -> u32 {
            match g.node(x) {
                Node::Input(i) => i,
                _ => reg[&x],
            }
        };
        for (pos, &n) in order.iter().enumerate() {
            let node = g.node(n);
            let mut ins = Instr {
                code: Code::Const,
                dst: 0,
                a: 0,
                b: 0,
                k: 0.0,
            };
            let mut pair: Option<Id> = None;
            match node {
                Node::Unary(f, a) => {
                    ins.a = operand_reg(&reg, a);
                    ins.code = match f {
                        Fun::Neg => Code::Neg,
                        Fun::Sin | Fun::Cos => match partner.get(&n) {
                            Some(&o) => {
                                pair = Some(o);
                                Code::SinCos
                            }
                            None if f == Fun::Sin => Code::Sin,
                            None => Code::Cos,
                        },
                        Fun::Tan => Code::Tan,
                        Fun::Exp => Code::Exp,
                        Fun::Log => Code::Log,
                        Fun::Sqrt => Code::Sqrt,
                    };
                }
                Node::PowI(a, k) => {
                    ins.code = Code::PowI;
                    ins.a = operand_reg(&reg, a);
                    ins.k = k as f64;
                }
                Node::Binary(op, a, b) => {
                    let (ca, cb) = (g.as_const(a), g.as_const(b));
                    match (op, ca, cb) {
                        (Bin::Add, Some(k), None) | (Bin::Add, None, Some(k)) => {
                            ins.code = Code::AddK;
                            ins.a = operand_reg(&reg, if ca.is_some() { b } else { a });
                            ins.k = k;
                        }
                        (Bin::Mul, Some(k), None) | (Bin::Mul, None, Some(k)) => {
                            ins.code = Code::MulK;
                            ins.a = operand_reg(&reg, if ca.is_some() { b } else { a });
                            ins.k = k;
                        }
                        (Bin::Sub, None, Some(k)) => {
                            ins.code = Code::AddK;
                            ins.a = operand_reg(&reg, a);
                            ins.k = -k;
                        }
                        (Bin::Sub, Some(k), None) => {
                            ins.code = Code::KSub;
                            ins.a = operand_reg(&reg, b);
                            ins.k = k;
                        }
                        (Bin::Div, Some(k), None) => {
                            ins.code = Code::KDiv;
                            ins.a = operand_reg(&reg, b);
                            ins.k = k;
                        }
                        (Bin::Div, None, Some(k)) => {
                            // a / k as a · (1/k) would round differently; keep the division
                            ins.code = Code::Div;
                            ins.a = operand_reg(&reg, a);
                            ins.b = u32::MAX;
                            ins.k = k;
                        }
                        (Bin::Pow, None, Some(k)) => {
                            ins.code = Code::Pow;
                            ins.a = operand_reg(&reg, a);
                            ins.b = u32::MAX;
                            ins.k = k;
                        }
                        (Bin::Pow, Some(k), None) => {
                            // kᵇ = exp(b ln k)
                            ins.code = Code::Pow;
                            ins.a = u32::MAX;
                            ins.b = operand_reg(&reg, b);
                            ins.k = k;
                        }
                        _ => {
                            ins.code = match op {
                                Bin::Add => Code::Add,
                                Bin::Sub => Code::Sub,
                                Bin::Mul => Code::Mul,
                                Bin::Div => Code::Div,
                                Bin::Pow => Code::Pow,
                            };
                            ins.a = operand_reg(&reg, a);
                            ins.b = operand_reg(&reg, b);
                        }
                    }
                }
                Node::Const(_) | Node::Input(_) => unreachable!("not in the order"),
            }
            // free operands whose last reader is this instruction
            for a in operands(n) {
                let lu = last_use.get(&a).copied().unwrap_or(0);
                if lu == pos && !matches!(g.node(a), Node::Input(_)) {
                    if let Some(&r) = reg.get(&a) {
                        if !is_free[r as usize] {
                            is_free[r as usize] = true;
                            free.push(r);
                        }
                    }
                }
            }
            ins.dst = alloc(&mut free, &mut is_free);
            reg.insert(n, ins.dst);
            if let Some(o) = pair {
                let second = alloc(&mut free, &mut is_free);
                reg.insert(o, second);
                // order the pair as (sin, cos)
                if matches!(node, Node::Unary(Fun::Cos, _)) {
                    reg.insert(n, second);
                    reg.insert(o, ins.dst);
                }
                ins.b = second;
            }
            code.push(ins);
        }
        let outputs = outputs
            .iter()
            .map(|&o| match g.node(o) {
                Node::Const(b) => Out::Const(f64::from_bits(b)),
                Node::Input(i) => Out::Reg(i),
                _ => Out::Reg(reg[&o]),
            })
            .collect();
        Tape {
            n_inputs,
            n_regs: n_regs as usize,
            code,
            outputs,
        }
    }

    /// Number of inputs the program reads (`vars` and `consts` of [`Tape::eval`] together).
    pub fn num_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Number of outputs it writes.
    pub fn num_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Number of instructions.
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// Whether the program has no instructions (every output an input or a constant).
    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// Registers the program needs (inputs included).
    pub fn num_registers(&self) -> usize {
        self.n_regs
    }

    /// Evaluate: the inputs are the concatenation of `vars` followed by `consts` (as
    /// constants of `T`); `out` receives the outputs in order.
    #[inline]
    pub fn eval<T: Real>(&self, vars: &[&[T]], consts: &[f64], out: &mut [T]) {
        self.eval_into(vars, consts, &mut [out])
    }

    /// [`Self::eval`] with the outputs split over several slices (filled in order).
    #[inline]
    pub fn eval_into<T: Real>(&self, vars: &[&[T]], consts: &[f64], outs: &mut [&mut [T]]) {
        match self.n_regs {
            0..=16 => self.run::<T, 16>(vars, consts, outs),
            17..=64 => self.run::<T, 64>(vars, consts, outs),
            65..=STACK_REGISTERS => self.run::<T, STACK_REGISTERS>(vars, consts, outs),
            _ => {
                let mut regs = vec![T::zero(); self.n_regs];
                self.exec(&mut regs, vars, consts, outs)
            }
        }
    }

    #[inline]
    fn run<T: Real, const R: usize>(&self, vars: &[&[T]], consts: &[f64], outs: &mut [&mut [T]]) {
        let mut regs = [T::zero(); R];
        self.exec(&mut regs[..self.n_regs], vars, consts, outs)
    }

    #[inline]
    fn exec<T: Real>(&self, r: &mut [T], vars: &[&[T]], consts: &[f64], outs: &mut [&mut [T]]) {
        let mut i = 0;
        for v in vars {
            r[i..i + v.len()].copy_from_slice(v);
            i += v.len();
        }
        for &c in consts {
            r[i] = T::cst(c);
            i += 1;
        }
        debug_assert_eq!(i, self.n_inputs, "tape inputs");
        debug_assert_eq!(
            outs.iter().map(|o| o.len()).sum::<usize>(),
            self.outputs.len(),
            "tape outputs"
        );
        for ins in &self.code {
            let a = || r[ins.a as usize];
            let v = match ins.code {
                Code::Const => T::cst(ins.k),
                Code::Neg => -a(),
                Code::Sin => a().sin(),
                Code::Cos => a().cos(),
                Code::SinCos => {
                    let (s, c) = a().sin_cos();
                    r[ins.b as usize] = c;
                    s
                }
                Code::Tan => a().tan(),
                Code::Exp => a().exp(),
                Code::Log => a().ln(),
                Code::Sqrt => a().sqrt(),
                Code::Add => a() + r[ins.b as usize],
                Code::Sub => a() - r[ins.b as usize],
                Code::Mul => a() * r[ins.b as usize],
                Code::Div => {
                    if ins.b == u32::MAX {
                        a() / ins.k
                    } else {
                        a() / r[ins.b as usize]
                    }
                }
                Code::Pow => {
                    if ins.b == u32::MAX {
                        a().powf(ins.k)
                    } else if ins.a == u32::MAX {
                        (r[ins.b as usize] * ins.k.ln()).exp()
                    } else {
                        a().pow(r[ins.b as usize])
                    }
                }
                Code::PowI => a().powi(ins.k as i32),
                Code::AddK => a() + ins.k,
                Code::MulK => a() * ins.k,
                Code::KSub => -a() + ins.k,
                Code::KDiv => T::cst(ins.k) / a(),
            };
            r[ins.dst as usize] = v;
        }
        let mut src = self.outputs.iter();
        for out in outs.iter_mut() {
            for (o, s) in out.iter_mut().zip(&mut src) {
                *o = match *s {
                    Out::Reg(k) => r[k as usize],
                    Out::Const(c) => T::cst(c),
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Dual;
    use crate::symbolic::parse;

    fn build(srcs: &[&str]) -> (Graph, Vec<Id>) {
        let mut g = Graph::new();
        let ins: Vec<Id> = (0..3).map(|i| g.input(i)).collect();
        let resolve = move |n: &str| match n {
            "x" => Some(ins[0]),
            "y" => Some(ins[1]),
            "p" => Some(ins[2]),
            _ => None,
        };
        let ids = srcs
            .iter()
            .map(|s| parse(s, &mut g, &resolve).unwrap())
            .collect();
        (g, ids)
    }

    #[test]
    fn tape_matches_direct_evaluation() {
        let srcs = [
            "sin(x - y) * cos(x - y) + p * x^2 / y",
            "3 - x / 2 + 2 / y - (x + 1)^2.5 + 2^y",
            "exp(-x*y) * sqrt(p) - log(y) + tan(x)",
            "p",
            "4.5",
            "-(x*p) + cos(y)",
        ];
        let (g, ids) = build(&srcs);
        let tape = Tape::compile(&g, &ids, 3);
        assert!(
            tape.num_registers() < 3 + tape.len(),
            "registers are reused"
        );
        let (x, y, p) = (0.7, 1.9, 2.5);
        let mut out = vec![0.0; ids.len()];
        tape.eval(&[&[x, y]], &[p], &mut out);
        for (k, &id) in ids.iter().enumerate() {
            let direct = g.eval(id, &[x, y, p]);
            assert!(
                (out[k] - direct).abs() <= 1e-15 * direct.abs().max(1.0),
                "{}: {} vs {direct}",
                srcs[k],
                out[k]
            );
        }
        // dual numbers through the same tape give derivatives in x
        let xd = [Dual::new(x, 1.0), Dual::new(y, 0.0)];
        let mut outd = vec![Dual::cst(0.0); ids.len()];
        tape.eval(&[&xd], &[p], &mut outd);
        let mut g2 = g.clone();
        for (k, &id) in ids.iter().enumerate() {
            let d = g2.diff(id, 0);
            let exact = g2.eval(d, &[x, y, p]);
            assert!((outd[k].eps - exact).abs() < 1e-12 * exact.abs().max(1.0));
        }
    }

    #[test]
    fn large_programs_fall_back_to_the_heap() {
        // a sum of many products, all outputs kept alive
        let mut g = Graph::new();
        let x = g.input(0);
        let mut outs = Vec::new();
        let mut acc = x;
        for k in 1..400 {
            let c = g.constant(k as f64);
            let t = g.mul(acc, c);
            acc = g.unary(Fun::Sin, t);
            outs.push(acc);
        }
        let tape = Tape::compile(&g, &outs, 1);
        assert!(tape.num_registers() > STACK_REGISTERS);
        let mut out = vec![0.0; outs.len()];
        tape.eval(&[&[0.3]], &[], &mut out);
        assert!((out[398] - g.eval(outs[398], &[0.3])).abs() < 1e-15);
    }
}
