//! Solve one built-in problem with SQP, printing every iteration (debug aid).
use dmoc::sqp::{SqpOptions, SqpSolver};
fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "infeasible".into());
    let mut o = SqpOptions {
        print_level: 1,
        ..Default::default()
    };
    for kv in std::env::args().skip(2) {
        o.set(&kv).unwrap();
    }
    let mut p = dmoc::hs::by_name(&name).expect("unknown problem");
    let s = SqpSolver::new(o).solve(&mut p).unwrap();
    println!(
        "{:?} f={} x={:?} msg={}",
        s.status, s.objective, s.x, s.message
    );
}
