//! AMPL `.nl` files: reader, exact derivatives, `.sol` writer and the AMPL solver protocol.
//!
//! # Mathematics
//! An `.nl` file describes
//!
//! ```text
//!     minimize (or maximize)  f(x) = c₀ + g₀ᵀx + e₀(x)
//!     subject to              l_i ≤ c_i(x) = J_iᵀx + e_i(x) ≤ u_i,   x_L ≤ x ≤ x_U
//! ```
//!
//! with linear parts from the `G`/`J` segments and nonlinear parts `e_i` given as expression
//! trees (`O`/`C` segments) over the variables and the *defined variables* (`V` segments,
//! `v_k = a_kᵀx + e_k(x)`, shared subexpressions). A maximized objective is passed to the
//! solvers as `min −f` ([`NlProblem::sign`]).
//!
//! Derivatives are exact (algorithmic differentiation, not finite differences): each body is
//! split into a constant, a linear part (never on a tape) and weighted nonlinear elements
//! `w_e φ_e(x_{S_e})` (the terms of top-level sums); each element is compiled into a tape.
//! Gradients and Jacobian rows come from one reverse sweep per element; the Hessian of the
//! Lagrangian `σ∇²f + Σ λ_i ∇²c_i` from forward-over-reverse Hessian-vector products, one per
//! variable of each element (`|S_e|` products of cost `O(tape length)`), scattered into a
//! lower-triangle pattern computed once. See `tape` for the sweep equations.
//!
//! # Modules
//! - `header`: the ten header lines; `reader`: text (`g`) and binary (`b`) bodies,
//!   segments `F S V C L O d x r b k J G`; `expr`: the expression graph and the file
//!   opcodes `o0..o82`; `tape`: compiled tapes; [`problem`]: the [`crate::nlp::Nlp`];
//!   [`sol`]: `.sol` files; [`ampl`]: `dmoc STUB -AMPL`.
//!
//! Unsupported features are refused with an error naming them: imported functions (`F`),
//! logical constraints (`L`), complementarity constraints (bound kind 5), piecewise-linear
//! terms (`o64`), symbolic/string operands, and (by option) integer variables.

pub mod ampl;
pub(crate) mod expr;
pub(crate) mod header;
pub mod problem;
pub(crate) mod reader;
pub mod sol;
pub(crate) mod tape;

use std::path::Path;

pub use header::{Format, Header};
pub use problem::{IntegerPolicy, NlOptions, NlProblem};
pub use reader::{NlModel, Suffix};

use crate::error::Error;

/// Parse `.nl` bytes (`path` is used in messages only).
pub fn parse(data: &[u8], path: &str) -> Result<NlModel, Error> {
    let perr = |message: String| Error::Parse {
        path: path.to_string(),
        message,
    };
    let (h, pos) = Header::parse(data).map_err(perr)?;
    reader::parse_body(data, h, pos).map_err(perr)
}

/// Read and parse an `.nl` file.
pub fn read_model(path: &Path) -> Result<NlModel, Error> {
    let data = crate::input::read_bytes(path, crate::input::InputKind::Nl)?;
    parse(&data, &path.display().to_string())
}

/// Read an `.nl` file and set it up as a problem with exact derivatives.
pub fn load(path: &Path, opts: &NlOptions) -> Result<NlProblem, Error> {
    let model = read_model(path)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "nl".into());
    NlProblem::new(model, &name, opts)
}
