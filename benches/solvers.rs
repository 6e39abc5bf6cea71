//! Median time per solve of Ipopt and SQP on the built-in problem set, side by side.
//!
//! `cargo bench --bench solvers [-- REPEATS]` (default 31 solves per problem and solver).
//! Not a test: it asserts nothing about speed, it reports it.

use dmoc::compare::{self, Row};
use dmoc::solver::{SolverKind, SolverSettings};

fn main() {
    let repeats: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(31);
    let cases = compare::builtin_cases();
    let solvers = [SolverKind::Ipopt, SolverKind::Sqp];
    // one untimed pass to warm caches and the dynamic loader
    let _ = compare::run(&cases, &solvers, &SolverSettings::default(), 1);
    let rows = compare::run(&cases, &solvers, &SolverSettings::default(), repeats);
    let find = |p: &str, s: SolverKind| -> &Row {
        rows.iter()
            .find(|r| r.problem == p && r.solver == s)
            .expect("row")
    };
    println!("median wall time per solve over {repeats} solves (µs)");
    println!(
        "{:<12} {:>10} {:>10} {:>9}   {:<14} {:<14}",
        "problem", "ipopt", "sqp", "sqp/ipopt", "ipopt status", "sqp status"
    );
    let mut log_sum = 0.0;
    let mut count = 0;
    let (mut tot_i, mut tot_s) = (0.0, 0.0);
    for c in &cases {
        let (ri, rs) = (
            find(&c.name, SolverKind::Ipopt),
            find(&c.name, SolverKind::Sqp),
        );
        let (ti, ts) = (ri.time_s.unwrap_or(f64::NAN), rs.time_s.unwrap_or(f64::NAN));
        let ratio = ts / ti;
        if ratio.is_finite() && ratio > 0.0 {
            log_sum += ratio.ln();
            count += 1;
        }
        tot_i += ti;
        tot_s += ts;
        let st = |r: &Row| r.status.map_or("error", |s| s.as_str()).to_string();
        println!(
            "{:<12} {:>10.1} {:>10.1} {:>9.3}   {:<14} {:<14}",
            c.name,
            ti * 1e6,
            ts * 1e6,
            ratio,
            st(ri),
            st(rs)
        );
    }
    println!(
        "{:<12} {:>10.1} {:>10.1} {:>9.3}   (sum of medians; ratio of sums)",
        "total",
        tot_i * 1e6,
        tot_s * 1e6,
        tot_s / tot_i
    );
    println!(
        "geometric mean of the per-problem ratios sqp/ipopt: {:.3}",
        (log_sum / count.max(1) as f64).exp()
    );
}
