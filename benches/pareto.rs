//! Benchmark of the main job (not a test): `cargo bench --bench pareto [-- quick]`.
//!
//! Prints, measured side by side in one run:
//! - one evaluation over the 1156 samples of the robot arm: F only, F + ∇F (adjoint), and
//!   F + ∇F + Gauss–Newton Hessian, with 1 and 2 threads (median of repeated runs);
//! - one reference point and the whole 36-point front, Gauss–Newton vs quasi-Newton Hessian,
//!   1 vs 2 threads;
//! - the deterministic DMOC solve and how it grows with the number of intervals: Ipopt,
//!   SQP (exact Hessian) and SQP (BFGS) side by side (`-- dmoc-n` runs only this part;
//!   committed as `bench/results/sqp_dmoc_n.md`).
//!
//! `-- front` runs only issue 18's figures on 2 threads: one evaluation (F, F + ∇F,
//! F + ∇F + Gauss–Newton, median of 50) and the paper's 36-point front (median of 3 runs),
//! and compares that front with `bench/results/front_before_issue18.csv` (main before the
//! issue); committed as `bench/results/pareto_speed.md`.

use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{front_of, ocp_of, samples_of};
use dmoc::app;
use dmoc::moo::FrontMethod;
use dmoc::moo::{FrontState, HessianChoice};
use dmoc::objectives::{Evaluation, Level};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// Solver iterations and passes over the samples of a front, over all its points.
fn totals(state: &FrontState) -> (usize, usize) {
    let iters = state.points.iter().map(|q| q.iterations).sum();
    let passes = state
        .points
        .iter()
        .map(|q| q.sample_passes.iter().sum::<usize>())
        .sum();
    (iters, passes)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn eval_times(pf: &ProblemFile, u: &[f64], reps: usize) -> [f64; 3] {
    let model = app::build(pf).unwrap();
    let samples = samples_of(pf).unwrap();
    let mut obj = model.objectives(&samples);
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
    let pf = ProblemFile::builtin().unwrap();
    if std::env::args().any(|a| a == "symbolic") {
        let det = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
        symbolic_vs_hand_coded(&det.controls_flat(), if quick { 10 } else { 50 });
        return;
    }
    if std::env::args().any(|a| a == "front") {
        front_speed(&pf);
        return;
    }
    if std::env::args().any(|a| a == "dmoc-n") {
        println!("# DMOC robot arm vs N: Ipopt and the built-in SQP (exact Hessian and BFGS)\n");
        println!(
            "Made by `cargo bench --bench pareto -- dmoc-n{} > bench/results/sqp_dmoc_n.md` \
             (`benches/pareto.rs`, `dmoc_vs_n`): problems/two_link.toml with `[ocp] intervals \
             = N`, all solvers in one run. {} cores, shared; times are noisy. 'path' is the \
             SQP's automatic choice.",
            if quick { " quick" } else { "" },
            std::thread::available_parallelism().map_or(1, |n| n.get())
        );
        dmoc_vs_n(&pf, quick);
        return;
    }
    let settings = SolverSettings::default();
    let det = ocp_of(&pf, SolverKind::Ipopt, &settings, None).unwrap();
    let u = det.controls_flat();
    let samples = samples_of(&pf).unwrap().len();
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

    symbolic_vs_hand_coded(&u, if quick { 10 } else { 50 });

    println!("\n== Pareto front: solvers and Hessians side by side ==");
    println!(
        "{:<7} {:<14} {:>7} {:>7} {:>10} {:>13} {:>10} {:>16}",
        "solver",
        "hessian",
        "threads",
        "points",
        "total [s]",
        "per point [s]",
        "iter/point",
        "passes/point"
    );
    let mut sqp = SolverSettings::default();
    // SQP's exact-Hessian mode does not converge on the DMOC problem from the default guess;
    // its damped BFGS does (the reference-point solves then also use BFGS).
    sqp.set(SolverKind::Sqp, "hessian=bfgs").unwrap();
    // (solver, settings, Hessian, threads, points): the slow quasi-Newton runs get fewer points.
    let n = if quick { 5 } else { 36 };
    let runs: Vec<(SolverKind, &SolverSettings, HessianChoice, usize, usize)> = vec![
        (
            SolverKind::Ipopt,
            &settings,
            HessianChoice::GaussNewton,
            2,
            n,
        ),
        (
            SolverKind::Ipopt,
            &settings,
            HessianChoice::GaussNewton,
            1,
            n,
        ),
        (
            SolverKind::Ipopt,
            &settings,
            HessianChoice::QuasiNewton,
            2,
            5,
        ),
        (
            SolverKind::Sqp,
            &sqp,
            HessianChoice::QuasiNewton,
            2,
            if quick { 5 } else { 9 },
        ),
    ];
    let mut fronts = Vec::new();
    for (kind, s, hessian, threads, points) in runs {
        let mut p = pf.clone();
        let mut ps = p.pareto.clone().unwrap_or_default();
        ps.points = points;
        ps.hessian = hessian;
        p.pareto = Some(ps);
        let t = Instant::now();
        let state = pool(threads)
            .install(|| front_of(&p, FrontMethod::ReferencePoint, kind, s))
            .unwrap();
        let total = t.elapsed().as_secs_f64();
        let np = state.points.len() as f64;
        let (iters, passes) = totals(&state);
        println!(
            "{:<7} {:<14} {:>7} {:>7} {:>10.2} {:>13.3} {:>10.1} {:>16.1}",
            kind.as_str(),
            format!("{hessian:?}"),
            threads,
            state.points.len(),
            total,
            state.timing.per_point_s,
            iters as f64 / np,
            passes as f64 / np
        );
        fronts.push((kind, hessian, state));
    }
    let reference = &fronts[0].2;
    for (kind, hessian, f) in &fronts[1..] {
        // compare the points found at the same position `along` the walk
        let dev = f
            .points
            .iter()
            .filter_map(|b| {
                let a = reference.points.iter().find(|a| a.along == b.along)?;
                Some((a, b))
            })
            .map(|(a, b)| {
                ((a.j1 - b.j1) / a.j1)
                    .abs()
                    .max(((a.j2 - b.j2) / a.j2).abs())
            })
            .fold(0.0f64, f64::max);
        println!("largest relative deviation of the {kind}/{hessian:?} front from ipopt/GaussNewton: {dev:.1e}");
    }

    dmoc_vs_n(&pf, quick);
}

/// The deterministic DMOC solve and its growth with N: Ipopt, SQP with the exact Hessian
/// and SQP with damped BFGS (automatic path for both: dense up to 150 variables and 300
/// constraints, sparse beyond, where BFGS is limited-memory), side by side in one run;
/// prints a Markdown table (with `-- dmoc-n` a whole document: `cargo bench --bench pareto
/// -- dmoc-n > bench/results/sqp_dmoc_n.md`). Median of 5 solves (3 from N = 200 on; a
/// solve slower than 20 s is not repeated).
fn dmoc_vs_n(pf: &ProblemFile, quick: bool) {
    println!("\n== deterministic DMOC solve and its growth with N ==\n");
    println!("| N | variables | constraints | solver | median time [ms] | sqp/ipopt | runs | iterations | J1 | rel. diff J1 to Ipopt | status | path |");
    println!("|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---|");
    let ns: &[usize] = if quick {
        &[19, 100]
    } else {
        &[19, 50, 100, 200, 500, 1000]
    };
    let ipopt = SolverSettings::default();
    let exact = SolverSettings::default();
    let mut bfgs = SolverSettings::default();
    bfgs.set(SolverKind::Sqp, "hessian=bfgs").unwrap();
    bfgs.set(SolverKind::Sqp, "max_time_s=60").unwrap();
    let runs: [(&str, SolverKind, &SolverSettings); 3] = [
        ("ipopt", SolverKind::Ipopt, &ipopt),
        ("sqp exact", SolverKind::Sqp, &exact),
        ("sqp bfgs", SolverKind::Sqp, &bfgs),
    ];
    for &n in ns {
        let mut p = pf.clone();
        p.ocp.intervals = n;
        let mut t_ipopt = f64::NAN;
        let mut j_ipopt = f64::NAN;
        for &(name, kind, s) in &runs {
            let reps = if n < 200 { 5 } else { 3 };
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..reps {
                match ocp_of(&p, kind, s, None) {
                    Ok(r) => {
                        times.push(r.time_s);
                        let slow = r.time_s > 20.0;
                        last = Some(r);
                        if slow {
                            break;
                        }
                    }
                    Err(e) => {
                        println!("| {n} | | | {name} | | | | | | | error: {e} | |");
                        break;
                    }
                }
            }
            if let Some(r) = last {
                let runs = times.len();
                let t = median(times);
                if kind == SolverKind::Ipopt {
                    t_ipopt = t;
                    j_ipopt = r.j1;
                }
                println!(
                    "| {n} | {} | {} | {name} | {:.2} | {:.2} | {runs} | {} | {:.10} | {:.1e} | {} | {} |",
                    r.n_variables,
                    r.n_constraints,
                    t * 1e3,
                    t / t_ipopt,
                    r.iterations,
                    r.j1,
                    ((r.j1 - j_ipopt) / j_ipopt).abs(),
                    r.status,
                    sqp_path(&r.solution.message)
                );
            }
        }
    }
}

/// `dense` or `sparse` from an SQP message `… [dense path]` / `… [sparse path: …]`
/// (with `, L-BFGS` when the model is limited-memory BFGS); empty for Ipopt.
fn sqp_path(message: &str) -> String {
    let Some(tail) = message.rsplit_once('[').map(|(_, t)| t) else {
        return String::new();
    };
    let Some((path, _)) = tail.split_once(" path") else {
        return String::new();
    };
    if tail.contains("limited-memory BFGS") {
        format!("{path}, L-BFGS")
    } else {
        path.to_string()
    }
}

/// The cost of generality: the paper's arm written in a problem file (`kind = "lagrangian"`,
/// compiled expression tapes) against the hand-coded `TwoLinkArm`, one evaluation each over
/// the 1156 samples, interleaved in one run (2 threads).
fn symbolic_vs_hand_coded(u: &[f64], reps: usize) {
    println!("\n== the paper's arm: symbolic problem file vs hand-coded system (2 threads) ==");
    let built_in = ProblemFile::builtin().unwrap();
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/two_link_symbolic.toml");
    let symbolic = ProblemFile::load(&path).unwrap();
    let pool = pool(2);
    // alternate the two so that load changes on the shared machine hit both alike
    let mut t = [Vec::new(), Vec::new()];
    for _ in 0..5 {
        for (k, pf) in [&built_in, &symbolic].into_iter().enumerate() {
            t[k].push(pool.install(|| eval_times(pf, u, reps)));
        }
    }
    let med = |k: usize, level: usize| median(t[k].iter().map(|x| x[level]).collect());
    println!(
        "{:<12} {:>12} {:>14} {:>20}",
        "system", "F [ms]", "F+gradF [ms]", "F+gradF+GN [ms]"
    );
    for (k, name) in ["hand-coded", "symbolic"].into_iter().enumerate() {
        println!(
            "{name:<12} {:>12.3} {:>14.3} {:>20.3}",
            med(k, 0) * 1e3,
            med(k, 1) * 1e3,
            med(k, 2) * 1e3
        );
    }
    println!(
        "symbolic / hand-coded: F {:.2}x, F+gradF {:.2}x, with GN {:.2}x (target: within 3x)",
        med(1, 0) / med(0, 0),
        med(1, 1) / med(0, 1),
        med(1, 2) / med(0, 2)
    );
}

/// Issue 18's figures on 2 threads: one evaluation and the 36-point front, the front
/// compared with the one of main before the issue (`bench/results/front_before_issue18.csv`).
fn front_speed(pf: &ProblemFile) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let settings = SolverSettings::default();
    let det = ocp_of(pf, SolverKind::Ipopt, &settings, None).unwrap();
    let u = det.controls_flat();
    let samples = samples_of(pf).unwrap().len();
    println!(
        "machine: {cores} cores (shared); robot arm, {samples} samples, {} controls, 2 threads\n",
        u.len()
    );
    let pool = pool(2);
    let t = pool.install(|| eval_times(pf, &u, 50));
    println!("one evaluation at the deterministic controls (median of 50):");
    println!(
        "  F {:.3} ms, F+gradF {:.3} ms, F+gradF+GN {:.3} ms",
        t[0] * 1e3,
        t[1] * 1e3,
        t[2] * 1e3
    );
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..3 {
        let t0 = Instant::now();
        let state = pool
            .install(|| {
                front_of(
                    pf,
                    FrontMethod::ReferencePoint,
                    SolverKind::Ipopt,
                    &settings,
                )
            })
            .unwrap();
        times.push(t0.elapsed().as_secs_f64());
        last = Some(state);
    }
    let state = last.unwrap();
    let (iters, passes) = totals(&state);
    println!(
        "\n36-point front (dmoc pareto's run: deterministic solve + reference points), 3 runs: \
         median {:.3} s (runs {:?} s); {} points, {} Ipopt iterations, {} passes over the samples",
        median(times.clone()),
        times
            .iter()
            .map(|t| (t * 1e3).round() / 1e3)
            .collect::<Vec<_>>(),
        state.points.len(),
        iters,
        passes
    );
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("bench/results/front_before_issue18.csv");
    let Ok(text) = std::fs::read_to_string(&path) else {
        println!("(no {} to compare with)", path.display());
        return;
    };
    let mut worst = (0.0f64, 0i32);
    let mut matched = 0;
    let mut before = Vec::new();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("along"))
    {
        let f: Vec<&str> = line.split(',').collect();
        let (along, j1, j2): (i32, f64, f64) = (
            f[0].parse().unwrap(),
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
        );
        before.push((along, j1, j2));
        if let Some(p) = state.points.iter().find(|p| p.along == along) {
            matched += 1;
            let d = ((p.j1 - j1) / j1).abs().max(((p.j2 - j2) / j2).abs());
            if d > worst.0 {
                worst = (d, along);
            }
        }
    }
    println!(
        "front against main before issue 18 ({matched} points matched by position along the \
         walk): largest relative difference of J1/J2 {:.1e} (at along {:+})",
        worst.0, worst.1
    );
    // The targets follow the points, so a walk can slide along the front; the distance of
    // each point to the earlier front (the polyline through its points, relative: in units of
    // the point's own J1, J2) is what "the same front" means.
    before.sort_by_key(|b| b.0);
    let far = state
        .points
        .iter()
        .map(|p| {
            before
                .windows(2)
                .map(|w| {
                    let (a, b) = (
                        [w[0].1 / p.j1, w[0].2 / p.j2],
                        [w[1].1 / p.j1, w[1].2 / p.j2],
                    );
                    let d = [b[0] - a[0], b[1] - a[1]];
                    let t = (((1.0 - a[0]) * d[0] + (1.0 - a[1]) * d[1])
                        / (d[0] * d[0] + d[1] * d[1]))
                        .clamp(0.0, 1.0);
                    (a[0] + t * d[0] - 1.0).hypot(a[1] + t * d[1] - 1.0)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    println!(
        "largest relative distance of a point to the front before issue 18 (the polyline \
         through its points): {far:.1e}"
    );
}
