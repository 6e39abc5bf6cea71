//! The expression parser (grammar in [`super`]): text → nodes of a [`Graph`].
//!
//! ```text
//!   expr    = term (('+' | '-') term)*
//!   term    = unary (('*' | '/') unary)*
//!   unary   = ('-' | '+') unary | power
//!   power   = primary (('^' | '**') unary)?          right associative
//!   primary = number | name | function '(' expr ')' | '(' expr ')'
//! ```
//!
//! Names are resolved by the caller (coordinates, velocities, parameters); `pi` is the
//! constant π unless the caller defines it.

use super::graph::{Bin, Fun, Graph, Id};
use crate::input::excerpt;

/// The longest expression [`parse`] accepts, in bytes (1 MiB). Parsing is linear in the
/// length (about 0.1 s per MiB here), but everything built from an expression — its
/// derivatives, second derivatives and tapes — is a multiple of it; an expression this long is
/// generated, not written, and should be simplified before it is handed over.
pub const MAX_EXPRESSION_BYTES: usize = crate::input::InputKind::Expression.default_cap() as usize;

/// The deepest nesting [`parse`] accepts: parentheses, function calls, signs and exponents
/// together (the parser recurses once per level; the graph passes after it are iterative).
pub const MAX_DEPTH: usize = 200;

/// Bounds of one [`parse_with_limits`] call (defaults [`MAX_EXPRESSION_BYTES`], [`MAX_DEPTH`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Longest expression, bytes.
    pub max_bytes: usize,
    /// Deepest nesting, levels.
    pub max_depth: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_bytes: MAX_EXPRESSION_BYTES,
            max_depth: MAX_DEPTH,
        }
    }
}

/// A syntax error or an unknown name, with the 1-based column where it was found.
///
/// `near` quotes at most [`crate::input::EXCERPT_CHARS`] characters of the expression around the column
/// (`…` where it is cut); it is `None` when the expression is that short (a caller quotes it
/// whole). Names and numbers in `message` are cut the same way, so a message is short
/// whatever the expression.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("column {column}: {message}{}", near_text(near))]
pub struct ParseError {
    /// 1-based column (in characters) of the offending token.
    pub column: usize,
    /// What is wrong, for example `unknown name 'qq'` or `expected ')'`.
    pub message: String,
    /// The expression around the column when it is longer than the excerpt, else `None`.
    pub near: Option<String>,
}

fn near_text(near: &Option<String>) -> String {
    match near {
        Some(n) => format!(", near `{n}`"),
        None => String::new(),
    }
}

/// `text` quoted whole if short, else its first characters and `…` (names and numbers in
/// messages).
fn clip(text: &str) -> String {
    const KEEP: usize = 24;
    match text.char_indices().nth(KEEP) {
        None => text.to_string(),
        Some((k, _)) => format!("{}… ({} bytes)", &text[..k], text.len()),
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok<'s> {
    Num(f64),
    Name(&'s str),
    Op(u8),
    /// `**`
    Pow,
    LParen,
    RParen,
    End,
}

/// The tokens of `src` one at a time. Only ASCII is accepted, and the first other character
/// is an error, so every byte offset reached is also a character offset: a token's column is
/// its byte offset + 1, found in O(1).
struct Lexer<'s> {
    src: &'s str,
    pos: usize,
}

impl<'s> Lexer<'s> {
    /// The next token and its byte offset.
    fn next(&mut self) -> Result<(Tok<'s>, usize), (usize, String)> {
        let bytes = self.src.as_bytes();
        while self.pos < bytes.len() && bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        let start = self.pos;
        let Some(&c) = bytes.get(start) else {
            return Ok((Tok::End, start));
        };
        let mut i = start + 1;
        let tok = if c.is_ascii_digit() || c == b'.' {
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                let mut j = i + 1;
                if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
                    j += 1;
                }
                if j < bytes.len() && bytes[j].is_ascii_digit() {
                    while j < bytes.len() && bytes[j].is_ascii_digit() {
                        j += 1;
                    }
                    i = j;
                }
            }
            let text = &self.src[start..i];
            let v: f64 = text
                .parse()
                .map_err(|_| (start, format!("malformed number `{}`", clip(text))))?;
            Tok::Num(v)
        } else if c.is_ascii_alphabetic() || c == b'_' {
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            Tok::Name(&self.src[start..i])
        } else if c == b'*' && bytes.get(i) == Some(&b'*') {
            i += 1;
            Tok::Pow
        } else if b"+-*/^".contains(&c) {
            Tok::Op(c)
        } else if c == b'(' {
            Tok::LParen
        } else if c == b')' {
            Tok::RParen
        } else {
            let ch = self.src[start..].chars().next().unwrap_or('?');
            return Err((start, format!("unexpected character `{ch}`")));
        };
        self.pos = i;
        Ok((tok, start))
    }
}

struct Parser<'s, 'g, 'r> {
    src: &'s str,
    lexer: Lexer<'s>,
    /// The current token and its byte offset.
    tok: Tok<'s>,
    at: usize,
    g: &'g mut Graph,
    resolve: &'r dyn Fn(&str) -> Option<Id>,
    depth: usize,
    max_depth: usize,
}

/// Parse `src` into `g` within the default [`Limits`]. `resolve` maps a name to its node (an
/// input or a constant); names it does not know, other than `pi`, are errors.
pub fn parse(
    src: &str,
    g: &mut Graph,
    resolve: &dyn Fn(&str) -> Option<Id>,
) -> Result<Id, ParseError> {
    parse_with_limits(src, g, resolve, &Limits::default())
}

/// [`parse`] within the given bounds. Time and memory are linear in `src.len()`: one pass of
/// the lexer, one token of look-ahead, one graph node per operator at most.
pub fn parse_with_limits(
    src: &str,
    g: &mut Graph,
    resolve: &dyn Fn(&str) -> Option<Id>,
    limits: &Limits,
) -> Result<Id, ParseError> {
    if src.len() > limits.max_bytes {
        return Err(ParseError {
            column: 1,
            message: format!(
                "the expression is {} bytes long, over the limit of {} bytes for one expression",
                src.len(),
                limits.max_bytes
            ),
            near: excerpt(src, 0),
        });
    }
    let mut p = Parser {
        src,
        lexer: Lexer { src, pos: 0 },
        tok: Tok::End,
        at: 0,
        g,
        resolve,
        depth: 0,
        max_depth: limits.max_depth,
    };
    p.bump()?;
    if p.tok == Tok::End {
        return Err(p.error("empty expression"));
    }
    let e = p.expr()?;
    match p.tok {
        Tok::End => Ok(e),
        Tok::RParen => Err(p.error("unmatched `)`")),
        t => {
            let t = describe(&t);
            Err(p.error(&format!("expected an operator, found {t}")))
        }
    }
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Num(v) => format!("number `{}`", clip(&v.to_string())),
        Tok::Name(n) => format!("name `{}`", clip(n)),
        Tok::Op(c) => format!("`{}`", *c as char),
        Tok::Pow => "`**`".into(),
        Tok::LParen => "`(`".into(),
        Tok::RParen => "`)`".into(),
        Tok::End => "the end of the expression".into(),
    }
}

impl<'s> Parser<'s, '_, '_> {
    fn error_at(&self, at: usize, message: String) -> ParseError {
        ParseError {
            column: at + 1,
            message,
            near: excerpt(self.src, at),
        }
    }

    fn error(&self, message: &str) -> ParseError {
        self.error_at(self.at, message.to_string())
    }

    /// Move to the next token; the previous one is returned.
    fn bump(&mut self) -> Result<Tok<'s>, ParseError> {
        let t = self.tok;
        let (tok, at) = self
            .lexer
            .next()
            .map_err(|(at, message)| self.error_at(at, message))?;
        self.tok = tok;
        self.at = at;
        Ok(t)
    }

    /// One level deeper, for the token at byte `at` (the error points at it).
    fn enter(&mut self, at: usize) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > self.max_depth {
            return Err(self.error_at(at, format!(
                "expression nested too deeply (more than {} levels of parentheses, functions, signs and powers)",
                self.max_depth
            ),
            ));
        }
        Ok(())
    }

    fn expr(&mut self) -> Result<Id, ParseError> {
        let mut a = self.term()?;
        loop {
            let op = match self.tok {
                Tok::Op(b'+') => Bin::Add,
                Tok::Op(b'-') => Bin::Sub,
                _ => return Ok(a),
            };
            self.bump()?;
            let b = self.term()?;
            a = self.g.binary(op, a, b);
        }
    }

    fn term(&mut self) -> Result<Id, ParseError> {
        let mut a = self.unary()?;
        loop {
            let op = match self.tok {
                Tok::Op(b'*') => Bin::Mul,
                Tok::Op(b'/') => Bin::Div,
                _ => return Ok(a),
            };
            self.bump()?;
            let b = self.unary()?;
            a = self.g.binary(op, a, b);
        }
    }

    fn unary(&mut self) -> Result<Id, ParseError> {
        let at = self.at;
        match self.tok {
            Tok::Op(b'-') => {
                self.bump()?;
                self.enter(at)?;
                let a = self.unary()?;
                self.depth -= 1;
                Ok(self.g.neg(a))
            }
            Tok::Op(b'+') => {
                self.bump()?;
                self.enter(at)?;
                let a = self.unary();
                self.depth -= 1;
                a
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Id, ParseError> {
        let base = self.primary()?;
        if matches!(self.tok, Tok::Op(b'^') | Tok::Pow) {
            let at = self.at;
            self.bump()?;
            self.enter(at)?;
            let e = self.unary()?;
            self.depth -= 1;
            return Ok(self.g.binary(Bin::Pow, base, e));
        }
        Ok(base)
    }

    fn primary(&mut self) -> Result<Id, ParseError> {
        let at = self.at;
        match self.bump()? {
            Tok::Num(v) => Ok(self.g.constant(v)),
            Tok::LParen => {
                self.enter(at)?;
                let e = self.expr()?;
                self.depth -= 1;
                if self.bump()? != Tok::RParen {
                    return Err(self.error_at(at, "`(` is never closed".into()));
                }
                Ok(e)
            }
            Tok::Name(name) => {
                if self.tok == Tok::LParen {
                    let Some(f) = Fun::by_name(name) else {
                        return Err(self.error_at(
                            at,
                            format!(
                                "unknown function `{}` (known: sin cos tan exp log sqrt)",
                                clip(name)
                            ),
                        ));
                    };
                    self.bump()?;
                    self.enter(at)?;
                    let a = self.expr()?;
                    self.depth -= 1;
                    if self.bump()? != Tok::RParen {
                        return Err(self.error_at(at, format!("`{name}(` is never closed")));
                    }
                    return Ok(self.g.unary(f, a));
                }
                if let Some(id) = (self.resolve)(name) {
                    return Ok(id);
                }
                if name == "pi" {
                    return Ok(self.g.constant(std::f64::consts::PI));
                }
                if Fun::by_name(name).is_some() {
                    return Err(self.error_at(
                        at,
                        format!("function `{name}` needs an argument in parentheses"),
                    ));
                }
                Err(self.error_at(at, format!("unknown name `{}`", clip(name))))
            }
            t => Err(self.error_at(
                at,
                format!("expected a number, a name or `(`, found {}", describe(&t)),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(src: &str, x: f64, y: f64) -> Result<f64, ParseError> {
        let mut g = Graph::new();
        let (ix, iy) = (g.input(0), g.input(1));
        let resolve = move |n: &str| match n {
            "x" => Some(ix),
            "y" => Some(iy),
            _ => None,
        };
        let id = parse(src, &mut g, &resolve)?;
        Ok(g.eval(id, &[x, y]))
    }

    #[test]
    fn precedence_and_associativity() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-14 * b.abs().max(1.0);
        assert!(close(eval("1 + 2 * 3", 0.0, 0.0).unwrap(), 7.0));
        assert!(close(eval("-x^2", 3.0, 0.0).unwrap(), -9.0));
        assert!(close(eval("2^3^2", 0.0, 0.0).unwrap(), 512.0));
        assert!(close(eval("2**-1", 0.0, 0.0).unwrap(), 0.5));
        assert!(close(eval("(x - y) / 2 / 4", 9.0, 1.0).unwrap(), 1.0));
        assert!(close(eval("x - y - 1", 9.0, 1.0).unwrap(), 7.0));
        assert!(close(eval("cos(pi)", 0.0, 0.0).unwrap(), -1.0));
        assert!(close(
            eval("sqrt(x) * exp(y) + log(x) - tan(y)", 2.0, 0.3).unwrap(),
            2f64.sqrt() * 0.3f64.exp() + 2f64.ln() - 0.3f64.tan()
        ));
        assert!(close(eval("1.5e-3*x", 2.0, 0.0).unwrap(), 3e-3));
        assert!(close(eval("+x*-y", 2.0, 3.0).unwrap(), -6.0));
    }

    #[test]
    fn errors_name_the_column() {
        let e = eval("x + zz", 0.0, 0.0).unwrap_err();
        assert_eq!(e.column, 5);
        assert!(e.message.contains("unknown name `zz`"), "{e}");
        let e = eval("sin(x", 0.0, 0.0).unwrap_err();
        assert!(e.message.contains("never closed"), "{e}");
        let e = eval("x + * y", 0.0, 0.0).unwrap_err();
        assert_eq!(e.column, 5);
        assert!(eval("", 0.0, 0.0).unwrap_err().message.contains("empty"));
        assert!(eval("x y", 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("expected an operator"));
        assert!(eval("x)", 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("unmatched"));
        assert!(eval("foo(x)", 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("unknown function"));
        assert!(eval("x # 2", 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("unexpected character"));
        assert!(eval("sin", 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("argument"));
        let deep = "(".repeat(500) + "x" + &")".repeat(500);
        assert!(eval(&deep, 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("deeply"));
        assert!(eval("1..2", 0.0, 0.0)
            .unwrap_err()
            .message
            .contains("malformed"));
    }

    #[test]
    fn errors_of_long_expressions_quote_a_window() {
        // an unknown name in the middle of 10^5 terms: its column, a 40-character window
        let mut src = vec!["x"; 50_000].join(" + ");
        src.push_str(" + zz + ");
        src.push_str(&vec!["y"; 50_000].join(" + "));
        let e = eval(&src, 0.0, 0.0).unwrap_err();
        // columns count from 1
        assert_eq!(e.column, src.find("zz").unwrap() + 1);
        assert!(e.message.contains("unknown name `zz`"), "{e}");
        let near = e.near.clone().unwrap();
        assert!(near.starts_with('…') && near.ends_with('…'), "{near}");
        assert_eq!(near.chars().count(), 40 + 2, "{near}");
        assert!(near.contains("x + zz + y"), "{near}");
        // a short expression is not quoted (the caller quotes it whole)
        assert_eq!(eval("x + zz", 0.0, 0.0).unwrap_err().near, None);
        // names and numbers in messages are cut too
        let long_name = "a".repeat(100_000);
        let e = eval(&long_name, 0.0, 0.0).unwrap_err();
        assert!(e.to_string().len() < 200, "{e}");
        assert!(e.message.contains("(100000 bytes)"), "{e}");
        let e = eval(&format!("x {}", "9".repeat(400)), 0.0, 0.0).unwrap_err();
        assert!(e.to_string().len() < 200, "{e}");
        // an error after non-ASCII text: the column counts characters
        let src = format!("{} é", "x +".repeat(30));
        let e = eval(&src, 0.0, 0.0).unwrap_err();
        assert_eq!(e.column, src.chars().position(|c| c == 'é').unwrap() + 1);
        assert!(e.message.contains("`é`"), "{e}");
    }

    #[test]
    fn the_length_and_depth_caps_hold() {
        let mut g = Graph::new();
        let x = g.input(0);
        let resolve = move |n: &str| (n == "x").then_some(x);
        let limits = Limits {
            max_bytes: 9,
            max_depth: 3,
        };
        assert!(parse_with_limits("x+x+x+x+x", &mut g, &resolve, &limits).is_ok());
        let e = parse_with_limits("x+x+x+x+x+", &mut g, &resolve, &limits).unwrap_err();
        assert!(
            e.message.contains("10 bytes long, over the limit of 9"),
            "{e}"
        );
        assert!(parse_with_limits("(((x)))", &mut g, &resolve, &limits).is_ok());
        let e = parse_with_limits("((-(x)))", &mut g, &resolve, &limits).unwrap_err();
        assert_eq!(e.column, 4);
        assert!(e.message.contains("more than 3 levels"), "{e}");
        assert_eq!(Limits::default().max_bytes, 1 << 20);
    }
}
