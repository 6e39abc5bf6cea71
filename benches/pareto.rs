//! Benchmark of the main job (not a test): `cargo bench --bench pareto [-- quick]`.
//!
//! Prints, measured side by side in one run:
//! - one evaluation over the 1156 samples of the robot arm: F only, F + ∇F (adjoint), and
//!   F + ∇F + Gauss–Newton Hessian, with 1 and 2 threads (median of repeated runs);
//! - one reference point and the whole 36-point front, Gauss–Newton vs quasi-Newton Hessian,
//!   1 vs 2 threads;
//! - the deterministic DMOC solve and how it grows with the number of intervals.

use std::time::Instant;

use dmoc::dmoc::solve_ocp;
use dmoc::moo::{pareto_front, samples_of, Evaluation, HessianChoice, Level, SampledObjectives};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};
use dmoc::vi::VariationalIntegrator;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn eval_times(pf: &ProblemFile, u: &[f64], reps: usize) -> [f64; 3] {
    let arm = pf.system.two_link();
    let task = pf.ocp.task();
    let spec = pf.ocp_spec().unwrap();
    let samples = samples_of(pf);
    let integ =
        VariationalIntegrator::new(&arm, spec.t_final / spec.intervals as f64, pf.ocp.newton);
    let mut obj =
        SampledObjectives::new(integ, &task, spec.q0, spec.qdot0, &samples, spec.intervals);
    let mut out = Evaluation::new(obj.num_controls());
    [Level::Value, Level::Gradient, Level::GaussNewton].map(|level| {
        obj.evaluate(u, level, &mut out).unwrap();
        median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    obj.evaluate(u, level, &mut out).unwrap();
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        )
    })
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let pf = ProblemFile::builtin();
    let settings = SolverSettings::default();
    let det = solve_ocp(&pf, SolverKind::Ipopt, &settings, None).unwrap();
    let u = det.controls_flat();
    let samples = samples_of(&pf).len();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "machine: {cores} cores; robot arm, {samples} samples, {} controls",
        u.len()
    );

    println!(
        "\n== one evaluation over all samples (median of {} runs) ==",
        if quick { 10 } else { 50 }
    );
    println!(
        "{:<8} {:>12} {:>14} {:>20}",
        "threads", "F [ms]", "F+gradF [ms]", "F+gradF+GN [ms]"
    );
    let mut by_threads = Vec::new();
    for threads in [1, 2] {
        let t = pool(threads).install(|| eval_times(&pf, &u, if quick { 10 } else { 50 }));
        println!(
            "{threads:<8} {:>12.3} {:>14.3} {:>20.3}",
            t[0] * 1e3,
            t[1] * 1e3,
            t[2] * 1e3
        );
        by_threads.push(t);
    }
    println!(
        "speed-up 2 vs 1 thread: F+gradF {:.2}x, with GN {:.2}x",
        by_threads[0][1] / by_threads[1][1],
        by_threads[0][2] / by_threads[1][2]
    );

    println!("\n== Pareto front (Ipopt) ==");
    println!(
        "{:<14} {:>7} {:>7} {:>10} {:>12} {:>10}",
        "hessian", "threads", "points", "total [s]", "per point [s]", "iter/point"
    );
    let runs: &[(HessianChoice, usize, usize)] = if quick {
        &[
            (HessianChoice::GaussNewton, 2, 5),
            (HessianChoice::QuasiNewton, 2, 5),
        ]
    } else {
        &[
            (HessianChoice::GaussNewton, 2, 36),
            (HessianChoice::GaussNewton, 1, 36),
            (HessianChoice::QuasiNewton, 2, 36),
        ]
    };
    for &(hessian, threads, points) in runs {
        let mut p = pf.clone();
        let mut ps = p.pareto.clone().unwrap_or_default();
        ps.points = points;
        ps.hessian = hessian;
        p.pareto = Some(ps);
        let t = Instant::now();
        let state = pool(threads)
            .install(|| pareto_front(&p, SolverKind::Ipopt, &settings, None, |_, _| Ok(())))
            .unwrap();
        let total = t.elapsed().as_secs_f64();
        let iters: usize = state.points.iter().map(|q| q.iterations).sum();
        println!(
            "{:<14} {:>7} {:>7} {:>10.2} {:>12.3} {:>10.1}",
            format!("{hessian:?}"),
            threads,
            state.points.len(),
            total,
            state.timing.per_point_s,
            iters as f64 / state.points.len() as f64
        );
    }

    println!("\n== deterministic DMOC solve (Ipopt, exact Hessian) ==");
    println!(
        "{:>6} {:>8} {:>10} {:>6} {:>12}",
        "N", "vars", "time [ms]", "iter", "J1"
    );
    let ns: &[usize] = if quick {
        &[19, 100]
    } else {
        &[19, 50, 100, 200, 500, 1000]
    };
    for &n in ns {
        let mut p = pf.clone();
        p.ocp.intervals = n;
        let times: Vec<f64> = (0..if n <= 100 { 5 } else { 1 })
            .map(|_| {
                solve_ocp(&p, SolverKind::Ipopt, &settings, None)
                    .unwrap()
                    .time_s
            })
            .collect();
        let r = solve_ocp(&p, SolverKind::Ipopt, &settings, None).unwrap();
        println!(
            "{:>6} {:>8} {:>10.2} {:>6} {:>12.6} {}",
            n,
            r.n_variables,
            median(times) * 1e3,
            r.iterations,
            r.j1,
            r.status
        );
    }
}
