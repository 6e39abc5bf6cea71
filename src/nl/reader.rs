//! Reading the body of an `.nl` file (after the header) into an [`NlModel`].
//!
//! Both formats go through the [`Source`] trait: the text reader ([`TextSource`]) works on
//! lines and whitespace-separated tokens (comments after `#` ignored), the binary reader
//! ([`BinarySource`]) on 1-byte letters, 4-byte integers, 2-byte short integers, 8-byte
//! doubles and length-prefixed strings (byte order from the header's `arith` field).
//! Segment parsing ([`parse_body`]) and expression parsing ([`parse_expr`], iterative, so
//! deep expressions cannot overflow the stack) are shared. Every error carries the line
//! (text) or byte offset (binary) where it was detected.

use super::expr::{Arena, Arity, ExprId, Lookup, Node, Op};
use super::header::{split_comment, Format, Header};

/// One token of an expression.
#[derive(Debug, Clone, PartialEq)]
pub enum Token {
    Num(f64),
    Var(i64),
    Op(i64),
    Str(String),
    Func(i64, i64),
}

/// The primitive reads the segment parser needs, implemented for both formats.
pub trait Source {
    /// Next segment letter, `None` at the end of the file.
    fn segment(&mut self) -> Result<Option<u8>, String>;
    fn int(&mut self) -> Result<i64, String>;
    fn real(&mut self) -> Result<f64, String>;
    /// A bound-kind digit (`0`..`5`).
    fn bound_kind(&mut self) -> Result<u8, String>;
    /// A name (suffix or function name).
    fn name(&mut self) -> Result<String, String>;
    /// Discard the rest of a record (text: the rest of the line).
    fn end_record(&mut self);
    fn expr_token(&mut self) -> Result<Token, String>;
    /// `"line N"` or `"byte offset N"`.
    fn location(&self) -> String;
    fn err(&self, msg: impl std::fmt::Display) -> String {
        format!("{}: {msg}", self.location())
    }
}

/// Text (`g`) body reader.
pub struct TextSource<'a> {
    data: &'a [u8],
    /// Start of the next unread line.
    pos: usize,
    /// Line number of the current line (1-based).
    line: usize,
    /// Unread part of the current line (comment removed).
    rest: &'a str,
}

impl<'a> TextSource<'a> {
    pub fn new(data: &'a [u8], pos: usize, first_line: usize) -> Self {
        TextSource {
            data,
            pos,
            line: first_line - 1,
            rest: "",
        }
    }

    /// Advance to the next line; `None` at end of file.
    fn raw_line(&mut self) -> Result<Option<&'a str>, String> {
        if self.pos >= self.data.len() {
            return Ok(None);
        }
        let start = self.pos;
        let end = self.data[start..]
            .iter()
            .position(|&c| c == b'\n')
            .map_or(self.data.len(), |p| start + p);
        self.pos = end + 1;
        self.line += 1;
        let bytes = &self.data[start..end];
        let bytes = bytes.strip_suffix(b"\r").unwrap_or(bytes);
        std::str::from_utf8(bytes)
            .map(Some)
            .map_err(|_| self.err("invalid (non-text) bytes in a text .nl file"))
    }

    /// Next non-blank line with its comment removed.
    fn line(&mut self) -> Result<Option<&'a str>, String> {
        loop {
            match self.raw_line()? {
                None => return Ok(None),
                Some(l) => {
                    let (body, _) = split_comment(l);
                    if !body.trim().is_empty() {
                        return Ok(Some(body.trim_start()));
                    }
                }
            }
        }
    }

    fn token(&mut self, what: &str) -> Result<&'a str, String> {
        loop {
            let t = self.rest.trim_start();
            if !t.is_empty() {
                let end = t.find(char::is_whitespace).unwrap_or(t.len());
                self.rest = &t[end..];
                return Ok(&t[..end]);
            }
            match self.line()? {
                Some(l) => self.rest = l,
                None => return Err(self.err(format!("file ends where {what} was expected"))),
            }
        }
    }
}

fn parse_int(tok: &str) -> Option<i64> {
    tok.parse::<i64>().ok()
}

fn parse_real(tok: &str) -> Option<f64> {
    tok.parse::<f64>().ok().filter(|v| !v.is_nan())
}

impl Source for TextSource<'_> {
    fn segment(&mut self) -> Result<Option<u8>, String> {
        if !self.rest.trim().is_empty() {
            return Err(self.err(format!("unexpected extra text `{}`", self.rest.trim())));
        }
        match self.line()? {
            None => Ok(None),
            Some(l) => {
                let c = l.as_bytes()[0];
                if !c.is_ascii() {
                    return Err(self.err("expected a segment letter, found non-ASCII text"));
                }
                self.rest = &l[1..];
                Ok(Some(c))
            }
        }
    }
    fn int(&mut self) -> Result<i64, String> {
        let t = self.token("an integer")?;
        parse_int(t).ok_or_else(|| self.err(format!("expected an integer, found `{t}`")))
    }
    fn real(&mut self) -> Result<f64, String> {
        let t = self.token("a number")?;
        parse_real(t).ok_or_else(|| self.err(format!("expected a number, found `{t}`")))
    }
    fn bound_kind(&mut self) -> Result<u8, String> {
        let t = self.token("a bound kind")?;
        match t.as_bytes() {
            [c @ b'0'..=b'5'] => Ok(c - b'0'),
            _ => Err(self.err(format!("expected a bound kind 0..5, found `{t}`"))),
        }
    }
    fn name(&mut self) -> Result<String, String> {
        Ok(self.token("a name")?.to_string())
    }
    fn end_record(&mut self) {
        self.rest = "";
    }
    fn expr_token(&mut self) -> Result<Token, String> {
        self.rest = "";
        // Strings may contain '#', so read the raw line first.
        let raw = loop {
            match self.raw_line()? {
                None => return Err(self.err("file ends inside an expression")),
                Some(l) if l.trim().is_empty() => continue,
                Some(l) => break l.trim_start(),
            }
        };
        let c = raw.as_bytes()[0];
        if !c.is_ascii() {
            return Err(self.err("expected an expression token, found non-ASCII text"));
        }
        if c == b'h' {
            let (len, s) = raw[1..]
                .split_once(':')
                .ok_or_else(|| self.err("bad string token (expected h<len>:<text>)"))?;
            let _: usize = len
                .trim()
                .parse()
                .map_err(|_| self.err(format!("bad string length `{len}`")))?;
            return Ok(Token::Str(s.to_string()));
        }
        let (body, _) = split_comment(&raw[1..]);
        self.rest = body;
        match c {
            b'n' | b's' | b'l' => Ok(Token::Num(self.real()?)),
            b'v' => Ok(Token::Var(self.int()?)),
            b'o' => Ok(Token::Op(self.int()?)),
            b'f' => {
                let i = self.int()?;
                let k = self.int()?;
                Ok(Token::Func(i, k))
            }
            _ => Err(self.err(format!(
                "unknown expression token `{}`",
                raw.chars().next().unwrap_or('?')
            ))),
        }
    }
    fn location(&self) -> String {
        format!("line {}", self.line)
    }
}

/// Binary (`b`) body reader.
pub struct BinarySource<'a> {
    data: &'a [u8],
    pos: usize,
    /// Offset of the item being read (for messages).
    item: usize,
    big_endian: bool,
}

impl<'a> BinarySource<'a> {
    pub fn new(data: &'a [u8], pos: usize, big_endian: bool) -> Self {
        BinarySource {
            data,
            pos,
            item: pos,
            big_endian,
        }
    }

    fn bytes<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        self.item = self.pos;
        let end = self.pos.checked_add(N).filter(|&e| e <= self.data.len());
        match end {
            Some(e) => {
                let mut b = [0u8; N];
                b.copy_from_slice(&self.data[self.pos..e]);
                self.pos = e;
                if self.big_endian {
                    b.reverse();
                }
                Ok(b)
            }
            None => Err(self.err(format!("file ends where {what} was expected"))),
        }
    }

    fn byte(&mut self, what: &str) -> Result<u8, String> {
        self.item = self.pos;
        match self.data.get(self.pos) {
            Some(&b) => {
                self.pos += 1;
                Ok(b)
            }
            None => Err(self.err(format!("file ends where {what} was expected"))),
        }
    }
}

impl Source for BinarySource<'_> {
    fn segment(&mut self) -> Result<Option<u8>, String> {
        if self.pos >= self.data.len() {
            return Ok(None);
        }
        self.byte("a segment letter").map(Some)
    }
    fn int(&mut self) -> Result<i64, String> {
        Ok(i32::from_le_bytes(self.bytes::<4>("an integer")?) as i64)
    }
    fn real(&mut self) -> Result<f64, String> {
        let v = f64::from_le_bytes(self.bytes::<8>("a number")?);
        if v.is_nan() {
            return Err(self.err("number is NaN"));
        }
        Ok(v)
    }
    fn bound_kind(&mut self) -> Result<u8, String> {
        match self.byte("a bound kind")? {
            c @ b'0'..=b'5' => Ok(c - b'0'),
            c => Err(self.err(format!(
                "expected a bound kind '0'..'5', found byte {c:#04x}"
            ))),
        }
    }
    fn name(&mut self) -> Result<String, String> {
        let len = self.int()?;
        let start = self.pos;
        if len < 0 || len as usize > self.data.len() - start {
            return Err(self.err(format!("bad name length {len}")));
        }
        self.pos = start + len as usize;
        Ok(String::from_utf8_lossy(&self.data[start..self.pos]).into_owned())
    }
    fn end_record(&mut self) {}
    fn expr_token(&mut self) -> Result<Token, String> {
        let c = self.byte("an expression token")?;
        let at = self.item;
        let t = match c {
            b'n' => Token::Num(self.real()?),
            b's' => Token::Num(i16::from_le_bytes(self.bytes::<2>("a short integer")?) as f64),
            b'l' => Token::Num(self.int()? as f64),
            b'v' => Token::Var(self.int()?),
            b'o' => Token::Op(self.int()?),
            b'h' => Token::Str(self.name()?),
            b'f' => {
                let i = self.int()?;
                let k = self.int()?;
                Token::Func(i, k)
            }
            _ => {
                self.item = at;
                return Err(self.err(format!("unknown expression token byte {c:#04x}")));
            }
        };
        Ok(t)
    }
    fn location(&self) -> String {
        format!("byte offset {}", self.item)
    }
}

/// A suffix (`S` segment): values attached to variables, constraints, objectives or the
/// problem. Read and kept; the solvers ignore them.
#[derive(Debug, Clone, PartialEq)]
pub struct Suffix {
    /// The suffix's name as written in the file (e.g. `sstatus`, `priority`).
    pub name: String,
    /// 0 variables, 1 constraints, 2 objectives, 3 problem.
    pub target: u8,
    /// Real-valued (`kind & 4`) or integer.
    pub real: bool,
    /// `(index, value)` pairs: the variable, constraint or objective index (0-based) and its
    /// value (integer suffixes converted to `f64`); entries not listed are 0.
    pub values: Vec<(usize, f64)>,
}

/// Everything an `.nl` file says about a problem, in the file's own terms.
#[derive(Debug, Clone)]
pub struct NlModel {
    /// The parsed header (counts of variables, constraints, nonzeros, …).
    pub header: Header,
    /// The expression graph all expression ids (`con_expr`, `obj_expr`, `defined`) point into.
    pub arena: Arena,
    /// Nonlinear part of each constraint (`C` segment).
    pub con_expr: Vec<ExprId>,
    /// Nonlinear part of each objective (`O` segment).
    pub obj_expr: Vec<ExprId>,
    /// `true` for maximized objectives.
    pub obj_maximize: Vec<bool>,
    /// Linear parts (`J` segments): `(variable, coefficient)`.
    pub con_linear: Vec<Vec<(usize, f64)>>,
    /// Linear parts (`G` segments).
    pub obj_linear: Vec<Vec<(usize, f64)>>,
    /// Lower variable bounds `x_L` (`b` segment; −∞ where absent or free).
    pub x_lower: Vec<f64>,
    /// Upper variable bounds `x_U` (`b` segment; +∞ where absent or free).
    pub x_upper: Vec<f64>,
    /// Lower constraint bounds `l_i` (`r` segment; −∞ where absent or free).
    pub g_lower: Vec<f64>,
    /// Upper constraint bounds `u_i` (`r` segment; +∞ where absent or free).
    pub g_upper: Vec<f64>,
    /// Starting point (`x` segment; 0 where absent).
    pub x0: Vec<f64>,
    /// Initial duals (`d` segment; 0 where absent).
    pub dual0: Vec<f64>,
    /// The suffixes (`S` segments), in file order.
    pub suffixes: Vec<Suffix>,
    /// Root node of each defined variable (`V` segment), indexed by `i - n`.
    pub defined: Vec<Option<ExprId>>,
}

/// Parse an expression in prefix order without recursion.
pub fn parse_expr<S: Source>(
    s: &mut S,
    arena: &mut Arena,
    n: usize,
    defined: &[Option<ExprId>],
) -> Result<ExprId, String> {
    struct Frame {
        op: Op,
        need: usize,
        base: usize,
    }
    let mut frames: Vec<Frame> = Vec::new();
    let mut vals: Vec<ExprId> = Vec::new();
    loop {
        let tok = s.expr_token()?;
        let mut done = match tok {
            Token::Num(v) => Some(arena.push(Node::Num(v))),
            Token::Var(i) => {
                if i >= 0 && (i as usize) < n {
                    Some(arena.push(Node::Var(i as u32)))
                } else if i >= 0 && (i as usize) - n < defined.len() {
                    match defined[i as usize - n] {
                        Some(root) => Some(root),
                        None => {
                            return Err(s.err(format!(
                                "defined variable v{i} is used before its V segment"
                            )))
                        }
                    }
                } else {
                    return Err(s.err(format!(
                        "variable index v{i} out of range ({n} variables, {} defined)",
                        defined.len()
                    )));
                }
            }
            Token::Op(code) => {
                let op = match Op::from_code(code) {
                    Lookup::Known(op) => op,
                    Lookup::Unsupported(what) => {
                        return Err(s.err(format!("{what} is not supported")))
                    }
                    Lookup::Unknown => return Err(s.err(format!("unknown opcode o{code}"))),
                };
                let need = match op.arity() {
                    Arity::Unary => 1,
                    Arity::Binary => 2,
                    Arity::Ternary => 3,
                    Arity::Nary => {
                        let k = s.int()?;
                        if k < 1 || k as usize > 1 << 28 {
                            return Err(s.err(format!(
                                "bad operand count {k} for o{code} ({})",
                                op.name()
                            )));
                        }
                        k as usize
                    }
                };
                frames.push(Frame {
                    op,
                    need,
                    base: vals.len(),
                });
                None
            }
            Token::Str(t) => {
                return Err(s.err(format!(
                    "string operand \"{t}\" is not supported (only numeric expressions)"
                )))
            }
            Token::Func(i, _) => {
                return Err(s.err(format!("imported function call f{i} is not supported")))
            }
        };
        while let Some(id) = done.take() {
            let Some(top) = frames.last() else {
                return Ok(id);
            };
            vals.push(id);
            if vals.len() - top.base < top.need {
                break;
            }
            let f = frames.pop().expect("frame");
            let a = &vals[f.base..];
            let node = match f.op.arity() {
                Arity::Unary => arena.push(Node::Unary(f.op, a[0])),
                Arity::Binary => arena.push(Node::Binary(f.op, a[0], a[1])),
                Arity::Ternary => arena.push(Node::Ternary(f.op, a[0], a[1], a[2])),
                Arity::Nary => {
                    let ops: Vec<ExprId> = a.to_vec();
                    arena.push_nary(f.op, &ops)
                }
            };
            vals.truncate(f.base);
            done = Some(node);
        }
    }
}

fn index<S: Source>(s: &mut S, count: usize, what: &str) -> Result<usize, String> {
    let i = s.int()?;
    if i < 0 || i as usize >= count {
        return Err(s.err(format!("{what} index {i} out of range (0..{count})")));
    }
    Ok(i as usize)
}

fn count<S: Source>(s: &mut S, max: usize, what: &str) -> Result<usize, String> {
    let k = s.int()?;
    if k < 0 || k as usize > max {
        return Err(s.err(format!("bad {what} count {k} (at most {max})")));
    }
    Ok(k as usize)
}

/// Read `kind [values]` bound records for `len` rows into `lo`, `up`.
fn bounds<S: Source>(
    s: &mut S,
    lo: &mut [f64],
    up: &mut [f64],
    constraints: bool,
) -> Result<(), String> {
    for i in 0..lo.len() {
        let kind = s.bound_kind()?;
        let (l, u) = match kind {
            0 => (s.real()?, s.real()?),
            1 => (f64::NEG_INFINITY, s.real()?),
            2 => (s.real()?, f64::INFINITY),
            3 => (f64::NEG_INFINITY, f64::INFINITY),
            4 => {
                let c = s.real()?;
                (c, c)
            }
            _ if constraints => {
                return Err(s.err(format!(
                    "constraint {i} is a complementarity condition (bound kind 5); complementarity is not supported"
                )))
            }
            _ => return Err(s.err(format!("variable {i}: bound kind 5 is only valid for constraints"))),
        };
        if l > u {
            return Err(s.err(format!(
                "{} {i}: lower bound {l} exceeds upper bound {u}",
                if constraints {
                    "constraint"
                } else {
                    "variable"
                }
            )));
        }
        lo[i] = l;
        up[i] = u;
        s.end_record();
    }
    Ok(())
}

fn linear<S: Source>(s: &mut S, n: usize, k: usize) -> Result<Vec<(usize, f64)>, String> {
    let mut v = Vec::with_capacity(k.min(n));
    for _ in 0..k {
        let j = index(s, n, "variable")?;
        let c = s.real()?;
        s.end_record();
        v.push((j, c));
    }
    Ok(v)
}

/// Parse the body of a file whose header is `h` and whose body starts at `pos`.
pub(crate) fn parse_body(data: &[u8], h: Header, pos: usize) -> Result<NlModel, String> {
    match h.format {
        Format::Text => {
            let mut s = TextSource::new(data, pos, 11);
            parse_segments(&mut s, h)
        }
        Format::Binary => {
            let mut s = BinarySource::new(data, pos, h.arith == 2);
            parse_segments(&mut s, h)
        }
    }
}

fn parse_segments<S: Source>(s: &mut S, h: Header) -> Result<NlModel, String> {
    let (n, m, nobj) = (h.n, h.m, h.nobj);
    if h.nlogical > 0 {
        return Err(format!(
            "line 2: the file declares {} logical constraints; logical constraints are not supported",
            h.nlogical
        ));
    }
    let mut arena = Arena::default();
    let mut con: Vec<Option<ExprId>> = vec![None; m];
    let mut obj: Vec<Option<ExprId>> = vec![None; nobj];
    let mut obj_max = vec![false; nobj];
    let mut con_linear: Vec<Option<Vec<(usize, f64)>>> = vec![None; m];
    let mut obj_linear: Vec<Option<Vec<(usize, f64)>>> = vec![None; nobj];
    let (mut xl, mut xu) = (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]);
    let (mut gl, mut gu) = (vec![f64::NEG_INFINITY; m], vec![f64::INFINITY; m]);
    let mut x0 = vec![0.0; n];
    let mut dual0 = vec![0.0; m];
    let mut suffixes = Vec::new();
    let mut defined: Vec<Option<ExprId>> = vec![None; h.ncom];
    let (mut seen_b, mut seen_r, mut seen_k) = (false, false, false);
    while let Some(letter) = s.segment()? {
        match letter {
            b'F' => {
                let _i = s.int()?;
                let _kind = s.int()?;
                let _nargs = s.int()?;
                let name = s.name()?;
                return Err(s.err(format!(
                    "imported function `{name}` (F segment) is not supported"
                )));
            }
            b'S' => {
                let kind = s.int()?;
                let k = s.int()?;
                let name = s.name()?;
                s.end_record();
                let target = (kind & 3) as u8;
                let real = kind & 4 != 0;
                let len = [n, m, nobj, 1][target as usize];
                if k < 0 || k as usize > len || !(0..256).contains(&kind) {
                    return Err(s.err(format!("suffix `{name}`: bad kind {kind} or count {k}")));
                }
                let mut values = Vec::with_capacity(k as usize);
                for _ in 0..k {
                    let i = index(s, len, "suffix entry")?;
                    let v = if real { s.real()? } else { s.int()? as f64 };
                    s.end_record();
                    values.push((i, v));
                }
                suffixes.push(Suffix {
                    name,
                    target,
                    real,
                    values,
                });
            }
            b'V' => {
                let i = s.int()?;
                let k = s.int()?;
                let _l = s.int()?;
                s.end_record();
                let idx = i - n as i64;
                if idx < 0 || idx as usize >= h.ncom {
                    return Err(s.err(format!(
                        "defined variable index {i} out of range ({n}..{})",
                        n + h.ncom
                    )));
                }
                let idx = idx as usize;
                if defined[idx].is_some() {
                    return Err(s.err(format!("defined variable v{i} is defined twice")));
                }
                if k < 0 || k as usize > n {
                    return Err(s.err(format!("bad linear term count {k}")));
                }
                let lin = linear(s, n, k as usize)?;
                let e = parse_expr(s, &mut arena, n, &defined)?;
                let root = if lin.is_empty() {
                    e
                } else {
                    let mut terms = Vec::with_capacity(lin.len() + 1);
                    for (j, c) in lin {
                        let v = arena.push(Node::Var(j as u32));
                        terms.push(if c == 1.0 {
                            v
                        } else {
                            let cn = arena.push(Node::Num(c));
                            arena.push(Node::Binary(Op::Mult, cn, v))
                        });
                    }
                    terms.push(e);
                    arena.push_nary(Op::Sum, &terms)
                };
                defined[idx] = Some(root);
            }
            b'C' => {
                let i = index(s, m, "constraint")?;
                s.end_record();
                if con[i].is_some() {
                    return Err(s.err(format!("constraint {i} has two C segments")));
                }
                con[i] = Some(parse_expr(s, &mut arena, n, &defined)?);
            }
            b'L' => {
                return Err(s.err("logical constraint (L segment) is not supported"));
            }
            b'O' => {
                let i = index(s, nobj, "objective")?;
                let sense = s.int()?;
                s.end_record();
                if obj[i].is_some() {
                    return Err(s.err(format!("objective {i} has two O segments")));
                }
                if sense != 0 && sense != 1 {
                    return Err(s.err(format!("objective sense must be 0 or 1, found {sense}")));
                }
                obj_max[i] = sense == 1;
                obj[i] = Some(parse_expr(s, &mut arena, n, &defined)?);
            }
            b'd' | b'x' => {
                let len = if letter == b'd' { m } else { n };
                let k = count(s, len, "initial value")?;
                s.end_record();
                for _ in 0..k {
                    let i = index(s, len, if letter == b'd' { "dual" } else { "variable" })?;
                    let v = s.real()?;
                    s.end_record();
                    if letter == b'd' {
                        dual0[i] = v;
                    } else {
                        x0[i] = v;
                    }
                }
            }
            b'r' => {
                s.end_record();
                if seen_r {
                    return Err(s.err("second r segment"));
                }
                seen_r = true;
                bounds(s, &mut gl, &mut gu, true)?;
            }
            b'b' => {
                s.end_record();
                if seen_b {
                    return Err(s.err("second b segment"));
                }
                seen_b = true;
                bounds(s, &mut xl, &mut xu, false)?;
            }
            b'k' => {
                let k = s.int()?;
                s.end_record();
                if seen_k || k < 0 || k as usize != n.saturating_sub(1) {
                    return Err(s.err(format!(
                        "k segment: expected {} column counts, found {k}",
                        n.saturating_sub(1)
                    )));
                }
                seen_k = true;
                let mut prev = 0i64;
                for _ in 0..k {
                    let c = s.int()?;
                    s.end_record();
                    if c < prev {
                        return Err(s.err(format!(
                            "k segment: cumulative column counts decrease ({prev} then {c})"
                        )));
                    }
                    prev = c;
                }
            }
            b'J' | b'G' => {
                let len = if letter == b'J' { m } else { nobj };
                let i = index(
                    s,
                    len,
                    if letter == b'J' {
                        "constraint"
                    } else {
                        "objective"
                    },
                )?;
                let k = count(s, n, "linear term")?;
                s.end_record();
                let lin = linear(s, n, k)?;
                let slot = if letter == b'J' {
                    &mut con_linear[i]
                } else {
                    &mut obj_linear[i]
                };
                if slot.is_some() {
                    return Err(s.err(format!("second {} segment for row {i}", letter as char)));
                }
                *slot = Some(lin);
            }
            c => {
                return Err(s.err(format!(
                    "unknown segment letter {}",
                    if c.is_ascii_graphic() {
                        format!("`{}`", c as char)
                    } else {
                        format!("byte {c:#04x}")
                    }
                )))
            }
        }
    }
    let end = s.location();
    if n > 0 && !seen_b {
        return Err(format!(
            "{end}: end of file: the b segment (variable bounds) is missing"
        ));
    }
    if m > 0 && !seen_r {
        return Err(format!(
            "{end}: end of file: the r segment (constraint bounds) is missing"
        ));
    }
    let con_expr = con
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            e.ok_or_else(|| format!("{end}: end of file: constraint {i} has no C segment"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let obj_expr = obj
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            e.ok_or_else(|| format!("{end}: end of file: objective {i} has no O segment"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(NlModel {
        header: h,
        arena,
        con_expr,
        obj_expr,
        obj_maximize: obj_max,
        con_linear: con_linear
            .into_iter()
            .map(Option::unwrap_or_default)
            .collect(),
        obj_linear: obj_linear
            .into_iter()
            .map(Option::unwrap_or_default)
            .collect(),
        x_lower: xl,
        x_upper: xu,
        g_lower: gl,
        g_upper: gu,
        x0,
        dual0,
        suffixes,
        defined,
    })
}
