use dmoc::ipopt::IpoptSolver;
use dmoc::nlp::{DenseProblem, Status};

#[test]
fn hs071_smoke() {
    let mut p = DenseProblem::builder("hs071", 4)
        .start(&[1.0, 5.0, 5.0, 1.0])
        .bounds(&[1.0; 4], &[5.0; 4])
        .objective(|x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
        .constraint(25.0, f64::INFINITY, |x| x[0] * x[1] * x[2] * x[3])
        .constraint(40.0, 40.0, |x| {
            x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]
        })
        .build()
        .unwrap();
    let s = IpoptSolver::default().solve(&mut p).unwrap();
    println!("{s:?}");
    assert_eq!(s.status, Status::Optimal);
    assert!((s.objective - 17.0140173).abs() < 1e-6);
}
