//! Expression graph of an `.nl` file and the operators of the file format.
//!
//! Expressions arrive in prefix (Polish) order, one token per line in text files. They are
//! stored in an arena ([`Arena`]) of [`Node`]s addressed by [`ExprId`]. A defined variable
//! (`V` segment, "common expression") becomes one node: the sum of its linear part and its
//! nonlinear expression; every later reference `v{n+k}` points to that node, so the arena is
//! a DAG and shared subexpressions are compiled once per element (see [`super::tape`]).
//!
//! Operators keep the *file* numbering `o0..o82` of "Writing .nl files" (D. M. Gay), which
//! differs from ASL's internal numbering above 58. Semantics (value and derivative of each
//! operator) are implemented in [`Op::eval2`] and [`super::tape`].

/// Index of a node in the [`Arena`].
pub type ExprId = u32;

/// The operators of the `.nl` format that dmoc evaluates, with their file opcode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Op {
    Plus,       // o0
    Minus,      // o1
    Mult,       // o2
    Div,        // o3
    Rem,        // o4  x - y*trunc(x/y)
    Pow,        // o5
    Less,       // o6  max(x - y, 0)
    Min,        // o11 n-ary
    Max,        // o12 n-ary
    Floor,      // o13
    Ceil,       // o14
    Abs,        // o15
    Neg,        // o16
    Or,         // o20
    And,        // o21
    Lt,         // o22
    Le,         // o23
    Eq,         // o24
    Ge,         // o28
    Gt,         // o29
    Ne,         // o30
    Not,        // o34
    If,         // o35 if c then a else b
    Tanh,       // o37
    Tan,        // o38
    Sqrt,       // o39
    Sinh,       // o40
    Sin,        // o41
    Log10,      // o42
    Log,        // o43
    Exp,        // o44
    Cosh,       // o45
    Cos,        // o46
    Atanh,      // o47
    Atan2,      // o48
    Atan,       // o49
    Asinh,      // o50
    Asin,       // o51
    Acosh,      // o52
    Acos,       // o53
    Sum,        // o54 n-ary
    IntDiv,     // o55 trunc(x/y)
    Precision,  // o56 x rounded to y significant digits
    Round,      // o57 x rounded to y decimal places
    Trunc,      // o58 x truncated to y decimal places
    Count,      // o59 n-ary: number of true arguments
    NumberOf,   // o60 n-ary: how many of args[1..] equal args[0]
    AtLeast,    // o62 x <= y
    AtMost,     // o63 x >= y
    Exactly,    // o66 x == y
    NotAtLeast, // o67
    NotAtMost,  // o68
    NotExactly, // o69
    AndList,    // o70 n-ary
    OrList,     // o71 n-ary
    ImpElse,    // o72 c ? a : b (logical)
    Iff,        // o73
    AllDiff,    // o74 n-ary
    SomeSame,   // o75 n-ary
    Pow1,       // o76 x^c (c constant)
    Pow2,       // o77 x^2
    CPow,       // o78 c^x (c constant)
}

/// How many operands an operator takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    Unary,
    Binary,
    Ternary,
    /// A count follows the opcode.
    Nary,
}

/// Result of looking up a file opcode.
pub enum Lookup {
    Known(Op),
    /// A valid opcode of the format that dmoc does not evaluate (name for the error).
    Unsupported(&'static str),
    Unknown,
}

impl Op {
    /// Operator of file opcode `code`.
    pub fn from_code(code: i64) -> Lookup {
        use Op::*;
        let op = match code {
            0 => Plus,
            1 => Minus,
            2 => Mult,
            3 => Div,
            4 => Rem,
            5 => Pow,
            6 => Less,
            11 => Min,
            12 => Max,
            13 => Floor,
            14 => Ceil,
            15 => Abs,
            16 => Neg,
            20 => Or,
            21 => And,
            22 => Lt,
            23 => Le,
            24 => Eq,
            28 => Ge,
            29 => Gt,
            30 => Ne,
            34 => Not,
            35 => If,
            37 => Tanh,
            38 => Tan,
            39 => Sqrt,
            40 => Sinh,
            41 => Sin,
            42 => Log10,
            43 => Log,
            44 => Exp,
            45 => Cosh,
            46 => Cos,
            47 => Atanh,
            48 => Atan2,
            49 => Atan,
            50 => Asinh,
            51 => Asin,
            52 => Acosh,
            53 => Acos,
            54 => Sum,
            55 => IntDiv,
            56 => Precision,
            57 => Round,
            58 => Trunc,
            59 => Count,
            60 => NumberOf,
            62 => AtLeast,
            63 => AtMost,
            66 => Exactly,
            67 => NotAtLeast,
            68 => NotAtMost,
            69 => NotExactly,
            70 => AndList,
            71 => OrList,
            72 => ImpElse,
            73 => Iff,
            74 => AllDiff,
            75 => SomeSame,
            76 => Pow1,
            77 => Pow2,
            78 => CPow,
            61 => return Lookup::Unsupported("numberof with symbolic arguments (o61)"),
            64 => return Lookup::Unsupported("piecewise-linear term (o64)"),
            65 => return Lookup::Unsupported("symbolic if-then-else (o65)"),
            79 => return Lookup::Unsupported("imported function call (o79)"),
            80 | 82 => return Lookup::Unsupported("internal ASL opcode (o80/o82)"),
            81 => return Lookup::Unsupported("string literal (o81)"),
            _ => return Lookup::Unknown,
        };
        Lookup::Known(op)
    }

    /// Number of operands.
    pub fn arity(self) -> Arity {
        use Op::*;
        match self {
            Floor | Ceil | Abs | Neg | Not | Tanh | Tan | Sqrt | Sinh | Sin | Log10 | Log | Exp
            | Cosh | Cos | Atanh | Atan | Asinh | Asin | Acosh | Acos | Pow2 => Arity::Unary,
            If | ImpElse => Arity::Ternary,
            Min | Max | Sum | Count | NumberOf | AndList | OrList | AllDiff | SomeSame => {
                Arity::Nary
            }
            _ => Arity::Binary,
        }
    }

    /// `true` for operators whose value is piecewise constant in their operands (rounding,
    /// comparisons, logic, counting): their derivative is zero wherever it exists.
    pub fn is_piecewise_constant(self) -> bool {
        use Op::*;
        matches!(
            self,
            Floor
                | Ceil
                | Or
                | And
                | Lt
                | Le
                | Eq
                | Ge
                | Gt
                | Ne
                | Not
                | IntDiv
                | Precision
                | Round
                | Trunc
                | Count
                | NumberOf
                | AtLeast
                | AtMost
                | Exactly
                | NotAtLeast
                | NotAtMost
                | NotExactly
                | AndList
                | OrList
                | Iff
                | AllDiff
                | SomeSame
        )
    }

    /// Value of a unary or binary operator (`b` is ignored for unary ones).
    pub fn eval2(self, a: f64, b: f64) -> f64 {
        use Op::*;
        let t = |c: bool| if c { 1.0 } else { 0.0 };
        match self {
            Plus => a + b,
            Minus => a - b,
            Mult => a * b,
            Div => a / b,
            Rem => a - b * (a / b).trunc(),
            Pow | Pow1 => pow(a, b),
            CPow => pow(a, b),
            Pow2 => a * a,
            Less => (a - b).max(0.0),
            Floor => a.floor(),
            Ceil => a.ceil(),
            Abs => a.abs(),
            Neg => -a,
            Or => t(a != 0.0 || b != 0.0),
            And => t(a != 0.0 && b != 0.0),
            Lt => t(a < b),
            Le => t(a <= b),
            Eq => t(a == b),
            Ge => t(a >= b),
            Gt => t(a > b),
            Ne => t(a != b),
            Not => t(a == 0.0),
            Tanh => a.tanh(),
            Tan => a.tan(),
            Sqrt => a.sqrt(),
            Sinh => a.sinh(),
            Sin => a.sin(),
            Log10 => a.log10(),
            Log => a.ln(),
            Exp => a.exp(),
            Cosh => a.cosh(),
            Cos => a.cos(),
            Atanh => a.atanh(),
            Atan2 => a.atan2(b),
            Atan => a.atan(),
            Asinh => a.asinh(),
            Asin => a.asin(),
            Acosh => a.acosh(),
            Acos => a.acos(),
            IntDiv => (a / b).trunc(),
            Precision => precision(a, b),
            Round => round_places(a, b, f64::round),
            Trunc => round_places(a, b, f64::trunc),
            AtLeast => t(a <= b),
            AtMost => t(a >= b),
            Exactly => t(a == b),
            NotAtLeast => t(a > b),
            NotAtMost => t(a < b),
            NotExactly => t(a != b),
            Iff => t((a != 0.0) == (b != 0.0)),
            // n-ary and ternary operators are evaluated by the tape.
            Min | Max | Sum | Count | NumberOf | AndList | OrList | AllDiff | SomeSame | If
            | ImpElse => f64::NAN,
        }
    }

    /// Short name for messages.
    pub fn name(self) -> String {
        format!("{self:?}").to_lowercase()
    }
}

/// `a^b` with the conventions of C's `pow` (integral exponents of negative bases allowed).
pub fn pow(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b.fract() == 0.0 && b.abs() < 64.0 {
        a.powi(b as i32)
    } else {
        a.powf(b)
    }
}

fn round_places(a: f64, places: f64, f: fn(f64) -> f64) -> f64 {
    let s = 10f64.powi(places.trunc().clamp(-300.0, 300.0) as i32);
    f(a * s) / s
}

fn precision(a: f64, digits: f64) -> f64 {
    if a == 0.0 || !a.is_finite() {
        return a;
    }
    let d = digits.trunc().clamp(1.0, 17.0) as usize;
    format!("{a:.*e}", d - 1).parse().unwrap_or(a)
}

/// One node of the expression graph.
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    Num(f64),
    /// Decision variable `x_j`.
    Var(u32),
    Unary(Op, ExprId),
    Binary(Op, ExprId, ExprId),
    Ternary(Op, ExprId, ExprId, ExprId),
    /// n-ary operator; the operands are `args[start..start + len]` of the arena.
    Nary(Op, u32, u32),
}

/// All expression nodes of a file.
#[derive(Debug, Clone, Default)]
pub struct Arena {
    pub nodes: Vec<Node>,
    /// Operand lists of n-ary nodes.
    pub args: Vec<ExprId>,
}

impl Arena {
    pub fn push(&mut self, n: Node) -> ExprId {
        self.nodes.push(n);
        (self.nodes.len() - 1) as ExprId
    }

    pub fn node(&self, id: ExprId) -> &Node {
        &self.nodes[id as usize]
    }

    /// Operands of n-ary node data.
    pub fn list(&self, start: u32, len: u32) -> &[ExprId] {
        &self.args[start as usize..(start + len) as usize]
    }

    /// A new n-ary node with the given operands.
    pub fn push_nary(&mut self, op: Op, operands: &[ExprId]) -> ExprId {
        let start = self.args.len() as u32;
        self.args.extend_from_slice(operands);
        self.push(Node::Nary(op, start, operands.len() as u32))
    }

    /// Children of a node (in operand order).
    pub fn children(&self, id: ExprId, out: &mut Vec<ExprId>) {
        out.clear();
        match *self.node(id) {
            Node::Num(_) | Node::Var(_) => {}
            Node::Unary(_, a) => out.push(a),
            Node::Binary(_, a, b) => out.extend([a, b]),
            Node::Ternary(_, a, b, c) => out.extend([a, b, c]),
            Node::Nary(_, s, l) => out.extend_from_slice(self.list(s, l)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opcode_table_round_trip() {
        for code in 0..90 {
            if let Lookup::Known(op) = Op::from_code(code) {
                assert!(!op.name().is_empty());
            }
        }
        assert!(matches!(Op::from_code(7), Lookup::Unknown));
        assert!(matches!(Op::from_code(64), Lookup::Unsupported(_)));
        assert_eq!(Op::Rem.eval2(7.5, 2.0), 1.5);
        assert_eq!(Op::Less.eval2(1.0, 3.0), 0.0);
        assert_eq!(Op::Round.eval2(1.2345, 2.0), 1.23);
        assert_eq!(Op::Precision.eval2(123456.0, 2.0), 120000.0);
        assert_eq!(pow(-2.0, 3.0), -8.0);
    }
}
