//! The ten header lines of an `.nl` file (text in both the `g` and the `b` format).
//!
//! ```text
//! g3 1 1 0            # format letter, number of options, options [, vbtol]
//!  n m nobj nranges neqns [nlogical]
//!  nlc nlo [ncc nlcc ndcc nzlb]
//!  nlnc lnc
//!  nlvc nlvo nlvb
//!  nwv nfunc [arith flags]
//!  nbv niv nlvbi nlvci nlvoi
//!  nzc nzo
//!  maxrownamelen maxcolnamelen
//!  comb comc como comc1 como1
//! ```
//! Everything after `#` on a line is a comment.

/// Text (`g`) or binary (`b`) body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `g` files: the body is text, one number or opcode per token.
    Text,
    /// `b` files: the body is binary (IEEE doubles and 4-byte integers; byte order from
    /// [`Header::arith`]).
    Binary,
}

/// The parsed header.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Text or binary body (the first letter of line 1).
    pub format: Format,
    /// The `g`/`b` line options (AMPL's `ampl_options[1..]`), echoed into `.sol` files.
    pub options: Vec<i64>,
    /// Present when option 2 equals 3.
    pub vbtol: Option<f64>,
    /// Problem name from the first line's comment, if any.
    pub name: Option<String>,
    /// Number of variables (line 2).
    pub n: usize,
    /// Number of constraints, algebraic only (line 2).
    pub m: usize,
    /// Number of objectives (line 2).
    pub nobj: usize,
    /// Number of range constraints `l_i < c_i(x) < u_i` with both bounds finite (line 2).
    pub nranges: usize,
    /// Number of equality constraints `l_i = u_i` (line 2).
    pub neqns: usize,
    /// Number of logical constraints (line 2, optional, 0 if absent; refused when > 0).
    pub nlogical: usize,
    /// Number of nonlinear constraints; they come first in constraint order (line 3).
    pub nlc: usize,
    /// Number of nonlinear objectives; they come first in objective order (line 3).
    pub nlo: usize,
    /// Number of complementarity conditions (line 3, optional, 0 if absent).
    pub ncc: usize,
    /// Number of nonlinear complementarity conditions (line 3, optional, 0 if absent).
    pub nlcc: usize,
    /// Number of nonlinear network constraints (line 4).
    pub nlnc: usize,
    /// Number of linear network constraints (line 4).
    pub lnc: usize,
    /// Number of variables appearing nonlinearly in constraints (line 5; they come first).
    pub nlvc: usize,
    /// Number of variables appearing nonlinearly in objectives (line 5).
    pub nlvo: usize,
    /// Number of variables nonlinear in both constraints and objectives (line 5; the first
    /// `nlvb` variables).
    pub nlvb: usize,
    /// Number of linear network variables (arcs) (line 6).
    pub nwv: usize,
    /// Number of imported functions (`F` segments) (line 6; files using them are refused).
    pub nfunc: usize,
    /// Arithmetic of a binary body (line 6, optional, 0 if absent): 2 means big-endian
    /// numbers, anything else little-endian.
    pub arith: i64,
    /// AMPL's flags (line 6, optional, 0 if absent; 1 = AMPL wants output suffixes); read,
    /// not used.
    pub flags: i64,
    /// Number of linear binary variables (line 7).
    pub nbv: usize,
    /// Number of linear integer (non-binary) variables (line 7).
    pub niv: usize,
    /// Number of integer variables nonlinear in both constraints and objectives (line 7).
    pub nlvbi: usize,
    /// Number of integer variables nonlinear in constraints only (line 7).
    pub nlvci: usize,
    /// Number of integer variables nonlinear in objectives only (line 7).
    pub nlvoi: usize,
    /// Number of nonzeros of the constraint Jacobian (`J` segment entries) (line 8).
    pub nzc: usize,
    /// Number of nonzeros of the objective gradients (`G` segment entries) (line 8).
    pub nzo: usize,
    /// Number of defined variables (`comb + comc + como + comc1 + como1`).
    pub ncom: usize,
}

impl Header {
    /// Parse the header from the start of `data`; returns it and the byte offset where the
    /// body begins. Errors name the line.
    pub(crate) fn parse(data: &[u8]) -> Result<(Header, usize), String> {
        match data.first() {
            Some(b'g') | Some(b'b') | Some(b'x') => {}
            Some(_) => {
                return Err(
                    "line 1: not an .nl file (the first line must start with `g` or `b`)".into(),
                )
            }
            None => return Err("line 1: empty file".into()),
        }
        let mut pos = 0usize;
        let mut lines: Vec<&[u8]> = Vec::with_capacity(10);
        while lines.len() < 10 {
            if pos >= data.len() {
                return Err(format!(
                    "line {}: file ends inside the header (10 lines expected)",
                    lines.len() + 1
                ));
            }
            let end = data[pos..]
                .iter()
                .position(|&c| c == b'\n')
                .map_or(data.len(), |p| pos + p);
            lines.push(&data[pos..end]);
            pos = (end + 1).min(data.len());
        }
        let text = |i: usize| -> Result<&str, String> {
            std::str::from_utf8(lines[i])
                .map_err(|_| format!("line {}: header line is not valid text", i + 1))
        };
        let first = text(0)?;
        let format = match first.as_bytes().first() {
            Some(b'g') => Format::Text,
            Some(b'b') => Format::Binary,
            Some(b'x') => {
                return Err("line 1: hexadecimal (`x`) .nl format is not supported".into())
            }
            _ => {
                return Err(
                    "line 1: not an .nl file (the first line must start with `g` or `b`)".into(),
                )
            }
        };
        let (body, comment) = split_comment(&first[1..]);
        let name = comment
            .and_then(|c| c.trim().strip_prefix("problem"))
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty());
        let toks: Vec<&str> = body.split_whitespace().collect();
        let num_opts: usize = match toks.first() {
            None => 0,
            Some(t) => t
                .parse()
                .map_err(|_| format!("line 1: bad option count `{t}`"))?,
        };
        if num_opts > 9 || toks.len() < 1 + num_opts {
            return Err(format!(
                "line 1: expected {num_opts} options after the format letter, found {}",
                toks.len().saturating_sub(1)
            ));
        }
        let mut options = Vec::with_capacity(num_opts);
        for t in &toks[1..1 + num_opts] {
            options.push(
                t.parse::<i64>()
                    .map_err(|_| format!("line 1: bad option `{t}`"))?,
            );
        }
        let vbtol = if options.get(1) == Some(&3) {
            let t = toks
                .get(1 + num_opts)
                .ok_or("line 1: option 2 is 3 but the vbtol value is missing")?;
            Some(
                t.parse::<f64>()
                    .map_err(|_| format!("line 1: bad vbtol `{t}`"))?,
            )
        } else {
            None
        };

        let ints = |i: usize, min: usize| -> Result<Vec<usize>, String> {
            let (body, _) = split_comment(text(i)?);
            let v = body
                .split_whitespace()
                .map(|t| {
                    t.parse::<usize>()
                        .map_err(|_| format!("line {}: bad header count `{t}`", i + 1))
                })
                .collect::<Result<Vec<_>, _>>()?;
            if v.len() < min {
                return Err(format!(
                    "line {}: expected at least {min} numbers, found {}",
                    i + 1,
                    v.len()
                ));
            }
            Ok(v)
        };
        let l2 = ints(1, 3)?;
        let l3 = ints(2, 2)?;
        let l4 = ints(3, 2)?;
        let l5 = ints(4, 3)?;
        // Line 6 may hold `arith` and `flags`; read as signed-agnostic usize.
        let l6 = ints(5, 2)?;
        let l7 = ints(6, 5)?;
        let l8 = ints(7, 2)?;
        let _l9 = ints(8, 2)?;
        let l10 = ints(9, 5)?;
        let get = |v: &[usize], i: usize| v.get(i).copied().unwrap_or(0);
        let h = Header {
            format,
            options,
            vbtol,
            name,
            n: l2[0],
            m: l2[1],
            nobj: l2[2],
            nranges: get(&l2, 3),
            neqns: get(&l2, 4),
            nlogical: get(&l2, 5),
            nlc: l3[0],
            nlo: l3[1],
            ncc: get(&l3, 2),
            nlcc: get(&l3, 3),
            nlnc: l4[0],
            lnc: l4[1],
            nlvc: l5[0],
            nlvo: l5[1],
            nlvb: l5[2],
            nwv: l6[0],
            nfunc: l6[1],
            arith: get(&l6, 2) as i64,
            flags: get(&l6, 3) as i64,
            nbv: l7[0],
            niv: l7[1],
            nlvbi: l7[2],
            nlvci: l7[3],
            nlvoi: l7[4],
            nzc: l8[0],
            nzo: l8[1],
            ncom: l10.iter().take(5).fold(0usize, |a, &b| a.saturating_add(b)),
        };
        // Counts are bounded by the file size (every variable has a bound record, every
        // constraint and objective a segment), which also bounds the memory we allocate.
        let len = data.len();
        for (what, v) in [
            ("variables", h.n),
            ("constraints", h.m),
            ("objectives", h.nobj),
            ("defined variables", h.ncom),
        ] {
            if v > len {
                return Err(format!(
                    "line 2: header claims {v} {what} but the file has only {len} bytes"
                ));
            }
        }
        if h.nlvb > h.nlvc.max(h.nlvo) || h.nlvc > h.n || h.nlvo > h.n {
            return Err(format!(
                "line 5: nonlinear variable counts {} {} {} are inconsistent with n = {}",
                h.nlvc, h.nlvo, h.nlvb, h.n
            ));
        }
        Ok((h, pos))
    }

    /// `true` for each variable declared integer or binary, following AMPL's variable
    /// order: nonlinear in both, in constraints only, in objectives only, linear arcs, other
    /// linear, linear binary, linear integer; integer ones come last in each nonlinear block.
    pub fn integer_variables(&self) -> Vec<bool> {
        let n = self.n;
        let mut int = vec![false; n];
        let mut mark = |end: usize, count: usize| {
            let end = end.min(n);
            for v in int.iter_mut().take(end).skip(end.saturating_sub(count)) {
                *v = true;
            }
        };
        let nlvb = self.nlvb;
        let nlvc = self.nlvc;
        let nonlinear_end = nlvc + self.nlvo.saturating_sub(nlvb);
        mark(nlvb, self.nlvbi);
        mark(nlvc, self.nlvci);
        mark(nonlinear_end, self.nlvoi);
        mark(n, self.niv);
        mark(n.saturating_sub(self.niv), self.nbv);
        int
    }

    /// The number of integer or binary variables.
    pub fn num_integer(&self) -> usize {
        self.nbv + self.niv + self.nlvbi + self.nlvci + self.nlvoi
    }
}

/// `(text before '#', comment after '#')`.
pub(crate) fn split_comment(s: &str) -> (&str, Option<&str>) {
    match s.find('#') {
        Some(p) => (&s[..p], Some(&s[p + 1..])),
        None => (s, None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_hs071_header() {
        let text = b"g3 1 1 0\t# problem hs071\n 4 2 1 0 1\n 2 1\n 0 0\n 4 4 4\n 0 0 0 1\n 0 0 0 0 0\n 8 4\n 0 0\n 0 0 0 0 0\nC0\n";
        let (h, pos) = Header::parse(text).unwrap();
        assert_eq!(h.format, Format::Text);
        assert_eq!((h.n, h.m, h.nobj, h.nzc, h.nzo), (4, 2, 1, 8, 4));
        assert_eq!(h.options, vec![1, 1, 0]);
        assert_eq!(h.name.as_deref(), Some("hs071"));
        assert_eq!(&text[pos..], b"C0\n");
    }

    #[test]
    fn truncated_header_names_line() {
        let e = Header::parse(b"g3 1 1 0\n 4 2 1 0 1\n").unwrap_err();
        assert!(e.starts_with("line 3"), "{e}");
    }
}
