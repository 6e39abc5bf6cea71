//! CUTE BT1 (debug aid): min 100x₁² + 100x₂² − x₁ − 100 s.t. x₁² + x₂² = 1.
use dmoc::nlp::DenseProblem;
use dmoc::sqp::{SqpOptions, SqpSolver};
fn main() {
    let mut o = SqpOptions {
        print_level: 1,
        ..Default::default()
    };
    for kv in std::env::args().skip(1) {
        o.set(&kv).unwrap();
    }
    let mut p = DenseProblem::builder("bt1", 2)
        .start(&[0.08, 0.06])
        .objective(|x| x[0] * x[0] * 100.0 + x[1] * x[1] * 100.0 - x[0] - 100.0)
        .constraint(0.0, 0.0, |x| x[0] * x[0] + x[1] * x[1] - 1.0)
        .build()
        .unwrap();
    let s = SqpSolver::new(o).solve(&mut p).unwrap();
    println!(
        "{:?} f={} x={:?} msg={}",
        s.status, s.objective, s.x, s.message
    );
}
