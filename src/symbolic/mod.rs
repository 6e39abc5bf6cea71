//! Symbolic expressions: parsing, exact symbolic derivatives and compiled evaluation.
//!
//! This is how a user writes a mechanical system in a problem file (mass matrix, potential,
//! input map and terminal residual as text, see [`crate::mechanics::symbolic`]). Three layers:
//!
//! - [`parse()`]: text → expression graph. Numbers, names, `+ - * / ^` (also `**`), unary minus,
//!   parentheses, `sin cos tan exp log sqrt`, the constant `pi`. `^` binds tighter than unary
//!   minus and is right associative (`-x^2 = -(x^2)`, `2^3^2 = 2^9`). Linear in the length
//!   of the text, which is at most [`parse::MAX_EXPRESSION_BYTES`] (1 MiB), nested at most
//!   [`parse::MAX_DEPTH`] levels; errors quote at most 40 characters around their column.
//!   Sums and products are not nested by the parser, so graphs may be far deeper than that:
//!   every pass over a graph (differentiation, evaluation, tape compilation) is iterative.
//! - [`graph`]: a hash-consed expression DAG. Equal subexpressions are one node (common
//!   subexpression elimination by construction); constants fold and the identities
//!   `x+0, x·1, x·0, x−x, −(−x), x^0, x^1` simplify as nodes are built. [`Graph::diff`]
//!   differentiates symbolically by the chain rule,
//!   `d(a·b) = da·b + a·db`, `d(a/b) = (da − (a/b)·db)/b`, `d(aⁿ) = n aⁿ⁻¹ da`,
//!   `d(aᵇ) = aᵇ(db·ln a + b·da/a)`, `d sin a = cos a·da`, `d cos a = −sin a·da`,
//!   `d tan a = (1 + tan²a)·da`, `d exp a = exp a·da`, `d ln a = da/a`, `d√a = da/(2√a)`,
//!   so derivatives of any order are again expressions, exact, and share nodes with the
//!   original.
//! - [`tape`]: a set of output nodes compiled into a straight-line program over a small
//!   register file (registers reused once a value is dead). It evaluates over any
//!   [`crate::ad::Real`] scalar — `f64` for values, nested duals where a caller needs more
//!   derivatives — and allocates nothing for programs of up to [`tape::STACK_REGISTERS`]
//!   live registers.

pub mod graph;
pub mod parse;
pub mod tape;

pub use graph::{Graph, Id};
pub use parse::{parse, ParseError};
pub use tape::Tape;
