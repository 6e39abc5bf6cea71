use dmoc::dmoc::solve_ocp;
use dmoc::moo::samples_of;
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};
use dmoc::vi::{Trajectory, VariationalIntegrator};
use std::time::Instant;
fn main() {
    let pf = ProblemFile::builtin();
    let det = solve_ocp(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    let u = det.controls_flat();
    let arm = pf.system.two_link();
    let spec = pf.ocp_spec().unwrap();
    let integ =
        VariationalIntegrator::new(&arm, spec.t_final / spec.intervals as f64, pf.ocp.newton);
    let s = samples_of(&pf);
    let mut traj = Trajectory::new(spec.intervals);
    let t = Instant::now();
    let mut it = 0;
    for p in &s.params {
        integ
            .simulate_with(
                &spec.q0,
                &spec.qdot0,
                &u,
                p,
                &mut traj,
                if it == 0 {
                    dmoc::vi::Guess::Extrapolate
                } else {
                    dmoc::vi::Guess::Previous
                },
            )
            .unwrap();
        it += traj.newton_iterations;
    }
    let el = t.elapsed().as_secs_f64();
    println!(
        "{} sims, {:.3} ms, newton iters per step {:.2}",
        s.len(),
        el * 1e3,
        it as f64 / (s.len() * spec.intervals) as f64
    );
}
