//! Writing AMPL `.sol` files.
//!
//! Layout (text): the solver message, a blank line, `Options`, the number of header options
//! and the options themselves (plus `vbtol` when option 2 is 3), then `m`, the number of
//! duals written, `n`, the number of primals written, the duals, the primals (both in the
//! `.nl` file's order), and `objno <i> <solve_result_num>`.
//!
//! Dual signs follow AMPL: for a minimization, the dual of a constraint is
//! `∂(optimal objective)/∂(right-hand side)`. With Ipopt's Lagrangian `f + λᵀg` that is
//! `−λ`; for a maximization (solved as `min −f`) it is `+λ`.

use super::problem::NlProblem;
use crate::nlp::{Solution, Status};

/// AMPL's `solve_result_num` for a status: 0-99 solved, 100-199 solved?, 200-299
/// infeasible, 300-399 unbounded, 400-499 limit, 500-599 failure.
pub fn solve_result_num(status: Status) -> i32 {
    match status {
        Status::Optimal => 0,
        Status::Acceptable => 100,
        Status::Infeasible => 200,
        Status::Unbounded => 300,
        Status::MaxIterations => 400,
        Status::UserStop => 401,
        Status::EvaluationError => 500,
        Status::Failure => 501,
        Status::Unresolved => 502,
    }
}

fn num(v: f64) -> String {
    // Shortest round-trip representation; AMPL reads `inf`-free decimal numbers.
    if v.is_finite() {
        format!("{v:?}")
    } else {
        "0".into()
    }
}

/// The `.sol` text for `solution` of `problem`, with `message` as the solver message.
pub fn write_sol(problem: &NlProblem, solution: &Solution, message: &str) -> String {
    let h = &problem.model.header;
    let mut out = String::new();
    for line in message.lines() {
        out.push_str(line);
        out.push('\n');
    }
    out.push('\n');
    out.push_str("Options\n");
    out.push_str(&format!("{}\n", h.options.len()));
    for o in &h.options {
        out.push_str(&format!("{o}\n"));
    }
    if let Some(v) = h.vbtol {
        out.push_str(&format!("{}\n", num(v)));
    }
    let (m, n) = (h.m, h.n);
    let have_duals = solution.constraint_multipliers.len() == m;
    let nd = if have_duals { m } else { 0 };
    out.push_str(&format!("{m}\n{nd}\n{n}\n{n}\n"));
    if have_duals {
        for &l in &solution.constraint_multipliers {
            out.push_str(&num(-problem.sign * l));
            out.push('\n');
        }
    }
    for &x in &solution.x {
        out.push_str(&num(x));
        out.push('\n');
    }
    out.push_str(&format!(
        "objno {} {}\n",
        problem.objective_index.unwrap_or(0),
        solve_result_num(solution.status)
    ));
    out
}
