//! Every `.nl` file parses (or is refused naming the feature), and the tape derivatives agree
//! with central differences on every CUTE file: on the vendored files (`tests/data/nl/`) always,
//! on the full corpus (`$DMOC_NL_CORPUS` or `../shared/nl`) when it is present.

mod common;

use std::path::{Path, PathBuf};

use common::{corpus, nl_files, vendored, vendored_file};
use dmoc::nl::{self, NlOptions};
use dmoc::nlp::Nlp;

/// Parse every `.nl` under `dir`: the files and the refused ones with their messages.
fn parse_all(dir: &Path) -> (Vec<PathBuf>, Vec<(PathBuf, String)>) {
    let files = nl_files(dir);
    let mut refused = Vec::new();
    for f in &files {
        match nl::load(f, &NlOptions::default()) {
            Ok(p) => {
                assert_eq!(p.num_variables(), p.model.header.n);
                println!("ok      {}", f.display());
            }
            Err(e) => {
                let msg = e.to_string();
                println!("refused {}: {msg}", f.display());
                assert!(
                    msg.contains("not supported"),
                    "{}: error does not name an unsupported feature: {msg}",
                    f.display()
                );
                refused.push((f.clone(), msg));
            }
        }
    }
    (files, refused)
}

#[test]
fn vendored_files_parse_or_are_refused_by_name() {
    let (files, refused) = parse_all(&vendored());
    // 36 CUTE models and 29 samples (see tests/data/nl/README.md).
    assert_eq!(files.len(), 65);
    let names: Vec<_> = refused
        .iter()
        .map(|(f, _)| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["bard1.nl"], "{refused:?}");
    assert!(refused[0].1.contains("complementarity"), "{}", refused[0].1);
}

#[test]
fn corpus_files_parse_or_are_refused_by_name() {
    let Some(dir) = corpus("corpus_files_parse_or_are_refused_by_name") else {
        return;
    };
    let (files, refused) = parse_all(&dir);
    assert!(
        files.len() >= 146 + 14,
        "only {} .nl files found",
        files.len()
    );
    assert!(refused.len() <= 2, "unexpected refusals: {refused:?}");
}

/// Every vendored data file (not the README, licences or `optima.csv`, which are ours) is a
/// byte-for-byte copy of the corpus file at the same path.
#[test]
fn vendored_files_are_unmodified_copies_of_the_corpus() {
    let Some(dir) = corpus("vendored_files_are_unmodified_copies_of_the_corpus") else {
        return;
    };
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else {
                out.push(p);
            }
        }
    }
    let root = vendored();
    let mut files = Vec::new();
    walk(&root.join("cute"), &mut files);
    walk(&root.join("samples"), &mut files);
    files.sort();
    assert!(files.len() > 65, "{} files", files.len());
    for f in &files {
        let rel = f.strip_prefix(&root).unwrap();
        let theirs = std::fs::read(dir.join(rel))
            .unwrap_or_else(|e| panic!("{}: not in the corpus: {e}", rel.display()));
        assert!(
            std::fs::read(f).unwrap() == theirs,
            "{} differs from the corpus copy",
            rel.display()
        );
    }
}

/// Outcome of [`fd_check`].
#[derive(Debug, Default)]
struct FdReport {
    checked: usize,
    wrong: Vec<String>,
    /// Entries that agree with no difference step while the difference quotients of the
    /// steps disagree among themselves by more than the tolerance (rounding noise, a kink):
    /// central differences can neither confirm nor refute them.
    unverifiable: usize,
    /// Entries that agree only with another step than the default one.
    larger_step: usize,
    /// Over unverifiable entries, the largest error to the closest difference quotient.
    worst_unverifiable: f64,
    worst: f64,
}

fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Central-difference quotients of `f`, `g` and the analytic `∇L` along column `j`.
struct Quot {
    f: f64,
    g: Vec<f64>,
    l: Vec<f64>,
}

/// Relative steps tried, the default first (each times `max(1, |x_j|)`): larger ones help
/// against rounding noise of large function values, smaller ones near kinks.
const STEPS: [f64; 6] = [1e-6, 1e-5, 1e-4, 1e-3, 1e-7, 1e-8];

/// Check tape derivatives against central differences at `x` on the columns `cols`:
/// gradient, Jacobian, and the Hessian of the Lagrangian (differences of the analytic `∇L`
/// with random `σ`, `λ`). An entry passes when `|analytic − fd| ≤ tol · max(1, |analytic|,
/// |fd|)` for the step `1e-6·max(1,|x_j|)`, or — when rounding noise of large function values
/// spoils that step — for one of the steps `1e-5, 1e-4, 1e-3, 1e-7, 1e-8` (counted separately).
fn fd_check(p: &mut dmoc::nl::NlProblem, x: &[f64], cols: &[usize], tol: f64) -> FdReport {
    let (n, m) = (p.num_variables(), p.num_constraints());
    let jac = p.jacobian_structure();
    let hess = p.hessian_structure().expect("exact Hessian");
    let mut st = 11u64;
    let sigma = 1.0 + 0.5 * splitmix(&mut st);
    let lambda: Vec<f64> = (0..m).map(|_| splitmix(&mut st)).collect();
    let mut jv = vec![0.0; jac.nnz()];
    let mut hv = vec![0.0; hess.nnz()];
    let mut grad = vec![0.0; n];
    p.gradient(x, &mut grad).unwrap();
    p.jacobian_values(x, &mut jv).unwrap();
    p.hessian_values(x, sigma, &lambda, &mut hv).unwrap();
    let jv0 = jv.clone();
    let mut jcol = vec![Vec::new(); n];
    for k in 0..jac.nnz() {
        jcol[jac.cols[k]].push((jac.rows[k], k));
    }
    let mut hcol = vec![Vec::new(); n];
    for k in 0..hess.nnz() {
        hcol[hess.cols[k]].push((hess.rows[k], k));
        if hess.rows[k] != hess.cols[k] {
            hcol[hess.rows[k]].push((hess.cols[k], k));
        }
    }
    let mut xp = x.to_vec();
    let mut eval = |p: &mut dmoc::nl::NlProblem,
                    xp: &mut [f64],
                    j: usize,
                    d: f64,
                    g: &mut [f64],
                    l: &mut [f64]| {
        xp[j] = x[j] + d;
        let f = p.objective(xp).unwrap();
        p.constraints(xp, g).unwrap();
        p.gradient(xp, l).unwrap();
        for v in l.iter_mut() {
            *v *= sigma;
        }
        p.jacobian_values(xp, &mut jv).unwrap();
        for k in 0..jac.nnz() {
            l[jac.cols[k]] += lambda[jac.rows[k]] * jv[k];
        }
        xp[j] = x[j];
        f
    };
    let mut quot = |p: &mut dmoc::nl::NlProblem, xp: &mut [f64], j: usize, rel: f64| -> Quot {
        let h = rel * x[j].abs().max(1.0);
        let (mut gp, mut gm, mut lp, mut lm) =
            (vec![0.0; m], vec![0.0; m], vec![0.0; n], vec![0.0; n]);
        let fp = eval(p, xp, j, h, &mut gp, &mut lp);
        let fm = eval(p, xp, j, -h, &mut gm, &mut lm);
        let d = 2.0 * h;
        Quot {
            f: (fp - fm) / d,
            g: gp.iter().zip(&gm).map(|(a, b)| (a - b) / d).collect(),
            l: lp.iter().zip(&lm).map(|(a, b)| (a - b) / d).collect(),
        }
    };
    let mut r = FdReport::default();
    let (mut ja, mut ha) = (vec![0.0; m], vec![0.0; n]);
    for &j in cols {
        // Analytic column j (entries absent from the patterns are 0).
        ja.fill(0.0);
        for &(i, k) in &jcol[j] {
            ja[i] += jv0[k];
        }
        ha.fill(0.0);
        for &(i, k) in &hcol[j] {
            ha[i] += hv[k];
        }
        // (part, row, analytic) for every entry that is nonzero analytically or by differences.
        let q0 = quot(p, &mut xp, j, STEPS[0]);
        let pick = |q: &Quot, part: u8, i: usize| match part {
            0 => q.f,
            1 => q.g[i],
            _ => q.l[i],
        };
        let mut entries: Vec<(u8, usize, f64)> = vec![(0, 0, grad[j])];
        entries.extend(
            (0..m)
                .filter(|&i| ja[i] != 0.0 || q0.g[i] != 0.0)
                .map(|i| (1, i, ja[i])),
        );
        entries.extend(
            (0..n)
                .filter(|&i| ha[i] != 0.0 || q0.l[i] != 0.0)
                .map(|i| (2, i, ha[i])),
        );
        let err = |a: f64, fd: f64| (a - fd).abs() / 1f64.max(a.abs()).max(fd.abs());
        let mut failing = Vec::new();
        for &(part, i, a) in &entries {
            r.checked += 1;
            let e = err(a, pick(&q0, part, i));
            if e <= tol {
                r.worst = r.worst.max(e);
            } else {
                failing.push((part, i, a));
            }
        }
        if failing.is_empty() {
            continue;
        }
        let more: Vec<Quot> = STEPS[1..].iter().map(|&s| quot(p, &mut xp, j, s)).collect();
        for (part, i, a) in failing {
            let fds: Vec<f64> = std::iter::once(&q0)
                .chain(&more)
                .map(|q| pick(q, part, i))
                .collect();
            if fds.iter().any(|&fd| err(a, fd) <= tol) {
                r.larger_step += 1;
                continue;
            }
            let (lo, hi) = fds
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            let name = ["grad", "jac", "hess"][part as usize];
            if err(hi, lo) > tol {
                r.unverifiable += 1;
                let best = fds
                    .iter()
                    .map(|&fd| err(a, fd))
                    .fold(f64::INFINITY, f64::min);
                r.worst_unverifiable = r.worst_unverifiable.max(best);
            } else {
                r.wrong.push(format!(
                    "{name}({i},{j}): analytic {a:e}, differences {fds:?}"
                ));
            }
        }
    }
    r
}

/// Columns checked: all for n ≤ 1000, else 200 spread evenly (always the first and last).
fn columns(n: usize) -> Vec<usize> {
    if n <= 1000 {
        (0..n).collect()
    } else {
        let mut c: Vec<usize> = (0..200).map(|k| k * (n - 1) / 199).collect();
        c.dedup();
        c
    }
}

#[test]
fn vendored_cute_derivatives_match_central_differences() {
    cute_derivatives_match_central_differences(&vendored().join("cute"), 36);
}

#[test]
fn corpus_cute_derivatives_match_central_differences() {
    if let Some(dir) = corpus("corpus_cute_derivatives_match_central_differences") {
        cute_derivatives_match_central_differences(&dir.join("cute"), 146);
    }
}

fn cute_derivatives_match_central_differences(dir: &Path, count: usize) {
    let files = nl_files(dir);
    assert_eq!(files.len(), count);
    let mut failures = Vec::new();
    let (mut total, mut unverifiable) = (0, 0);
    for f in &files {
        let mut p = nl::load(f, &NlOptions::default()).unwrap();
        let mut x = vec![0.0; p.num_variables()];
        p.initial_point(&mut x);
        let cols = columns(x.len());
        let r = fd_check(&mut p, &x, &cols, 1e-6);
        println!(
            "{:<10} n={:<6} m={:<6} columns {:<5} entries {:<7} worst {:.1e} other-step {} unverifiable {} (closest {:.1e}) wrong {}",
            p.name,
            p.num_variables(),
            p.num_constraints(),
            cols.len(),
            r.checked,
            r.worst,
            r.larger_step,
            r.unverifiable,
            r.worst_unverifiable,
            r.wrong.len()
        );
        assert!(r.checked > 0, "{}: nothing checked", p.name);
        total += r.checked;
        unverifiable += r.unverifiable;
        if r.unverifiable > 0 {
            // Second look at a nearby point where the differences may be better conditioned.
            let mut st = 3u64;
            let y: Vec<f64> = x
                .iter()
                .map(|&v| v + 1e-2 * v.abs().max(1.0) * splitmix(&mut st))
                .collect();
            let r2 = fd_check(&mut p, &y, &cols, 1e-6);
            println!(
                "{:<10} perturbed point: entries {} other-step {} unverifiable {} wrong {}",
                p.name,
                r2.checked,
                r2.larger_step,
                r2.unverifiable,
                r2.wrong.len()
            );
            if !r2.wrong.is_empty() {
                failures.push(format!(
                    "{} (perturbed): {}",
                    p.name,
                    r2.wrong[..r2.wrong.len().min(5)].join("; ")
                ));
            }
        }
        if !r.wrong.is_empty() {
            failures.push(format!(
                "{}: {}",
                p.name,
                r.wrong[..r.wrong.len().min(5)].join("; ")
            ));
        }
    }
    println!("checked {total} entries, {unverifiable} unverifiable by differences");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Difference noise must stay the exception, or the check would assert little.
    assert!(
        unverifiable * 100 < total,
        "{unverifiable} of {total} unverifiable"
    );
}

#[test]
fn vendored_sample_derivatives_match_central_differences() {
    // All 29 sample files but bard1 (refused: complementarity).
    assert_eq!(sample_derivatives_match(&vendored().join("samples")), 28);
}

#[test]
fn corpus_sample_derivatives_match_central_differences() {
    if let Some(dir) = corpus("corpus_sample_derivatives_match_central_differences") {
        let checked = sample_derivatives_match(&dir.join("samples"));
        assert!(checked >= 27, "only {checked} sample files checked");
    }
}

/// Derivative check of every loadable file under `dir`; returns how many were checked.
fn sample_derivatives_match(dir: &Path) -> usize {
    // Defined variables (ch3, nlwriter2), binary files, nonconvex couenne models, Pyomo output.
    let files = nl_files(dir);
    let mut checked = 0;
    for f in &files {
        let Ok(mut p) = nl::load(f, &NlOptions::default()) else {
            continue;
        };
        let mut x = vec![0.0; p.num_variables()];
        p.initial_point(&mut x);
        // Keep away from domain edges at an all-zero start (log, sqrt): a generic point.
        let mut st = 5u64;
        let x: Vec<f64> = x
            .iter()
            .map(|&v| v + 0.1 + 0.05 * splitmix(&mut st))
            .collect();
        let cols = columns(x.len());
        let r = fd_check(&mut p, &x, &cols, 1e-6);
        println!(
            "{:<14} entries {:<5} worst {:.1e} other-step {} unverifiable {} wrong {}",
            p.name,
            r.checked,
            r.worst,
            r.larger_step,
            r.unverifiable,
            r.wrong.len()
        );
        assert!(r.wrong.is_empty(), "{}: {:?}", p.name, r.wrong);
        assert_eq!(r.unverifiable, 0, "{}", p.name);
        checked += 1;
    }
    checked
}

#[test]
fn text_and_binary_files_of_the_same_model_agree() {
    let text = vendored_file("samples/nlwriter2/ex_text.nl");
    let binary = vendored_file("samples/nlwriter2/ex_binary.nl");
    let mut t = nl::load(&text, &NlOptions::default()).unwrap();
    let mut b = nl::load(&binary, &NlOptions::default()).unwrap();
    assert_eq!(t.model.suffixes, b.model.suffixes);
    assert_eq!(t.model.suffixes[0].name, "zork");
    assert_eq!(
        (t.model.x_lower.clone(), t.model.x_upper.clone()),
        (b.model.x_lower.clone(), b.model.x_upper.clone())
    );
    assert_eq!(
        (t.model.g_lower.clone(), t.model.g_upper.clone()),
        (b.model.g_lower.clone(), b.model.g_upper.clone())
    );
    assert_eq!(t.model.x0, b.model.x0);
    for x in [[0.3, 1.2], [1.1, -0.7]] {
        assert_eq!(t.objective(&x).unwrap(), b.objective(&x).unwrap());
        let (mut gt, mut gb) = (vec![0.0; 3], vec![0.0; 3]);
        t.constraints(&x, &mut gt).unwrap();
        b.constraints(&x, &mut gb).unwrap();
        assert_eq!(gt, gb);
    }
    // The range constraint (bound kind 0) of the model.
    assert_eq!((t.model.g_lower[2], t.model.g_upper[2]), (-4.0, 300.0));
}

#[test]
fn integer_variables_are_relaxed_or_refused() {
    let f = vendored_file("samples/couenne/circle.nl");
    let p = nl::load(&f, &NlOptions::default()).unwrap();
    assert_eq!(p.model.header.num_integer(), 1);
    assert!(
        p.warnings.iter().any(|w| w.contains("integer")),
        "{:?}",
        p.warnings
    );
    let opts = NlOptions {
        integer: nl::IntegerPolicy::Refuse,
        ..Default::default()
    };
    let e = nl::load(&f, &opts).unwrap_err().to_string();
    assert!(e.contains("integer"), "{e}");
}

#[test]
fn maximized_objective_is_negated_for_the_solver() {
    let f = vendored_file("samples/amplnlreader/hs6max.nl");
    let mut max = nl::load(&f, &NlOptions::default()).unwrap();
    assert!(max.model.obj_maximize[0]);
    assert_eq!(max.sign, -1.0);
    let x = [0.3, 0.4];
    let f = max.objective(&x).unwrap();
    assert_eq!(max.file_objective(f), -f);
}

#[test]
fn sol_file_layout() {
    let f = vendored_file("samples/hs071.pyomo610.nl");
    let mut p = nl::load(&f, &NlOptions::default()).unwrap();
    let s = dmoc::solver::solve(
        dmoc::solver::SolverKind::Ipopt,
        &Default::default(),
        &mut p,
        None,
        None,
    )
    .unwrap();
    let text = nl::sol::write_sol(&p, &s, "dmoc: test");
    let lines: Vec<&str> = text.lines().collect();
    // message, blank, Options, 3 options, m, m duals, n, n primals, duals, primals, objno.
    assert_eq!(
        &lines[..10],
        &[
            "dmoc: test",
            "",
            "Options",
            "3",
            "1",
            "1",
            "0",
            "2",
            "2",
            "4"
        ]
    );
    assert_eq!(lines[10], "4");
    assert_eq!(lines.len(), 11 + 2 + 4 + 1);
    assert_eq!(lines[17], "objno 0 0");
    let x: Vec<f64> = lines[13..17].iter().map(|l| l.parse().unwrap()).collect();
    assert_eq!(x, s.x);
    let d0: f64 = lines[11].parse().unwrap();
    assert!((d0 - 0.55229366).abs() < 1e-6, "AMPL-signed dual {d0}");
}

#[test]
fn ampl_protocol_writes_sol_next_to_the_stub() {
    let dir = std::env::temp_dir().join(format!("dmoc-ampl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stub = dir.join("hs071");
    std::fs::copy(
        vendored_file("samples/hs071.pyomo610.nl"),
        stub.with_extension("nl"),
    )
    .unwrap();
    let o = nl::ampl::run(&stub, "max_iter=100 tol=1e-9").unwrap();
    assert_eq!(o.solve_result_num, 0);
    let sol = std::fs::read_to_string(stub.with_extension("sol")).unwrap();
    assert!(sol.contains("options: max_iter=100 tol=1e-9"), "{sol}");
    assert!(sol.trim_end().ends_with("objno 0 0"), "{sol}");
    let o = nl::ampl::run(&stub, "max_iter=1").unwrap();
    assert_eq!(o.solve_result_num, 400);
    assert!(nl::ampl::run(&stub, "nonsense").is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn hessian_size_limit_falls_back_to_quasi_newton() {
    let f = vendored_file("samples/hs071.pyomo610.nl");
    let opts = NlOptions {
        max_hessian_work: 1,
        ..Default::default()
    };
    let mut p = nl::load(&f, &opts).unwrap();
    assert!(p.hessian_structure().is_none());
    assert!(
        p.warnings.iter().any(|w| w.contains("quasi-Newton")),
        "{:?}",
        p.warnings
    );
    let s = dmoc::solver::solve(
        dmoc::solver::SolverKind::Ipopt,
        &Default::default(),
        &mut p,
        None,
        None,
    )
    .unwrap();
    assert!(s.status.is_success(), "{:?}", s.status);
    assert!((p.file_objective(s.objective) - 17.0140173).abs() < 1e-5);
}
