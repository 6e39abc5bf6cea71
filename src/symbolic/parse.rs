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

/// A syntax error or an unknown name, with the 1-based column where it was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("column {column}: {message}")]
pub struct ParseError {
    pub column: usize,
    pub message: String,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    Op(char),
    /// `**`
    Pow,
    LParen,
    RParen,
    End,
}

struct Lexer<'s> {
    src: &'s str,
    toks: Vec<(Tok, usize)>,
}

impl<'s> Lexer<'s> {
    fn run(src: &'s str) -> Result<Vec<(Tok, usize)>, ParseError> {
        let mut lx = Lexer {
            src,
            toks: Vec::new(),
        };
        let bytes = src.as_bytes();
        let mut i = 0;
        while i < bytes.len() {
            let c = bytes[i] as char;
            let col = src[..i].chars().count() + 1;
            if c.is_ascii_whitespace() {
                i += 1;
            } else if c.is_ascii_digit() || c == '.' {
                let start = i;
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
                let text = &src[start..i];
                let v: f64 = text.parse().map_err(|_| ParseError {
                    column: col,
                    message: format!("malformed number `{text}`"),
                })?;
                lx.toks.push((Tok::Num(v), col));
            } else if c.is_ascii_alphabetic() || c == '_' {
                let start = i;
                while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                lx.toks.push((Tok::Name(src[start..i].to_string()), col));
            } else if c == '*' && i + 1 < bytes.len() && bytes[i + 1] == b'*' {
                lx.toks.push((Tok::Pow, col));
                i += 2;
            } else if "+-*/^".contains(c) {
                lx.toks.push((Tok::Op(c), col));
                i += 1;
            } else if c == '(' {
                lx.toks.push((Tok::LParen, col));
                i += 1;
            } else if c == ')' {
                lx.toks.push((Tok::RParen, col));
                i += 1;
            } else {
                let ch = src[i..].chars().next().unwrap_or('?');
                return Err(ParseError {
                    column: col,
                    message: format!("unexpected character `{ch}`"),
                });
            }
        }
        let end = lx.src.chars().count() + 1;
        lx.toks.push((Tok::End, end));
        Ok(lx.toks)
    }
}

struct Parser<'g, 'r> {
    toks: Vec<(Tok, usize)>,
    pos: usize,
    g: &'g mut Graph,
    resolve: &'r dyn Fn(&str) -> Option<Id>,
    depth: usize,
}

/// Nesting limit of parentheses and unary operators (keeps recursion bounded).
const MAX_DEPTH: usize = 200;

/// Parse `src` into `g`. `resolve` maps a name to its node (an input or a constant); names it
/// does not know, other than `pi`, are errors.
pub fn parse(
    src: &str,
    g: &mut Graph,
    resolve: &dyn Fn(&str) -> Option<Id>,
) -> Result<Id, ParseError> {
    let toks = Lexer::run(src)?;
    let mut p = Parser {
        toks,
        pos: 0,
        g,
        resolve,
        depth: 0,
    };
    if p.peek() == &Tok::End {
        return Err(p.error("empty expression"));
    }
    let e = p.expr()?;
    match p.peek() {
        Tok::End => Ok(e),
        Tok::RParen => Err(p.error("unmatched `)`")),
        t => {
            let t = describe(t);
            Err(p.error(&format!("expected an operator, found {t}")))
        }
    }
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Num(v) => format!("number `{v}`"),
        Tok::Name(n) => format!("name `{n}`"),
        Tok::Op(c) => format!("`{c}`"),
        Tok::Pow => "`**`".into(),
        Tok::LParen => "`(`".into(),
        Tok::RParen => "`)`".into(),
        Tok::End => "the end of the expression".into(),
    }
}

impl Parser<'_, '_> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    fn column(&self) -> usize {
        self.toks[self.pos].1
    }

    fn error(&self, message: &str) -> ParseError {
        ParseError {
            column: self.column(),
            message: message.to_string(),
        }
    }

    fn bump(&mut self) -> Tok {
        let t = self.toks[self.pos].0.clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    fn enter(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error("expression nested too deeply"));
        }
        Ok(())
    }

    fn expr(&mut self) -> Result<Id, ParseError> {
        let mut a = self.term()?;
        loop {
            let op = match self.peek() {
                Tok::Op('+') => Bin::Add,
                Tok::Op('-') => Bin::Sub,
                _ => return Ok(a),
            };
            self.bump();
            let b = self.term()?;
            a = self.g.binary(op, a, b);
        }
    }

    fn term(&mut self) -> Result<Id, ParseError> {
        let mut a = self.unary()?;
        loop {
            let op = match self.peek() {
                Tok::Op('*') => Bin::Mul,
                Tok::Op('/') => Bin::Div,
                _ => return Ok(a),
            };
            self.bump();
            let b = self.unary()?;
            a = self.g.binary(op, a, b);
        }
    }

    fn unary(&mut self) -> Result<Id, ParseError> {
        match self.peek() {
            Tok::Op('-') => {
                self.bump();
                self.enter()?;
                let a = self.unary()?;
                self.depth -= 1;
                Ok(self.g.neg(a))
            }
            Tok::Op('+') => {
                self.bump();
                self.enter()?;
                let a = self.unary();
                self.depth -= 1;
                a
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Id, ParseError> {
        let base = self.primary()?;
        if matches!(self.peek(), Tok::Op('^') | Tok::Pow) {
            self.bump();
            self.enter()?;
            let e = self.unary()?;
            self.depth -= 1;
            return Ok(self.g.binary(Bin::Pow, base, e));
        }
        Ok(base)
    }

    fn primary(&mut self) -> Result<Id, ParseError> {
        let col = self.column();
        match self.bump() {
            Tok::Num(v) => Ok(self.g.constant(v)),
            Tok::LParen => {
                self.enter()?;
                let e = self.expr()?;
                self.depth -= 1;
                if self.bump() != Tok::RParen {
                    return Err(ParseError {
                        column: col,
                        message: "`(` is never closed".into(),
                    });
                }
                Ok(e)
            }
            Tok::Name(name) => {
                if self.peek() == &Tok::LParen {
                    let Some(f) = Fun::by_name(&name) else {
                        return Err(ParseError {
                            column: col,
                            message: format!(
                                "unknown function `{name}` (known: sin cos tan exp log sqrt)"
                            ),
                        });
                    };
                    self.bump();
                    self.enter()?;
                    let a = self.expr()?;
                    self.depth -= 1;
                    if self.bump() != Tok::RParen {
                        return Err(ParseError {
                            column: col,
                            message: format!("`{name}(` is never closed"),
                        });
                    }
                    return Ok(self.g.unary(f, a));
                }
                if let Some(id) = (self.resolve)(&name) {
                    return Ok(id);
                }
                if name == "pi" {
                    return Ok(self.g.constant(std::f64::consts::PI));
                }
                if Fun::by_name(&name).is_some() {
                    return Err(ParseError {
                        column: col,
                        message: format!("function `{name}` needs an argument in parentheses"),
                    });
                }
                Err(ParseError {
                    column: col,
                    message: format!("unknown name `{name}`"),
                })
            }
            t => Err(ParseError {
                column: col,
                message: format!("expected a number, a name or `(`, found {}", describe(&t)),
            }),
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
}
