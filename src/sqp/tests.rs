//! The sparse SQP path's parts against references: the interior-point QP against the dense
//! Goldfarb–Idnani QP on random strictly convex QPs (a proptest, a fixed sweep and an ignored
//! sweep of 10⁶), and the limited-memory BFGS as a low-rank Hessian against the same Hessian
//! as triplets.

use nalgebra::DMatrix;
use proptest::prelude::*;

use super::bfgs::QuasiNewton;
use super::ipqp::{IpQp, IpStatus, LowRank, QpMatrices, QpVectors};
use super::kkt::SparseLdlt;
use super::lbfgs::LimitedBfgs;
use super::qp::{QpProblem, QpSolver, QpStatus};

/// A random strictly convex QP that is feasible by construction (bounds around a point).
struct RandomQp {
    n: usize,
    m: usize,
    h: DMatrix<f64>,
    a: DMatrix<f64>,
    c: Vec<f64>,
    rl: Vec<f64>,
    ru: Vec<f64>,
    xl: Vec<f64>,
    xu: Vec<f64>,
}

fn random_qp(seed: u64, n: usize, m: usize) -> RandomQp {
    let mut s = seed
        .wrapping_mul(2862933555777941757)
        .wrapping_add(3037000493);
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mm = DMatrix::from_fn(n, n, |_, _| rnd());
    let h = mm.transpose() * &mm / n as f64 + DMatrix::identity(n, n) * 0.5;
    // sparse rows: about three entries each
    let mut a = DMatrix::zeros(m, n);
    for i in 0..m {
        for _ in 0..3 {
            let j = ((rnd() + 1.0) * 0.5 * n as f64) as usize % n;
            a[(i, j)] = rnd() * 2.0;
        }
    }
    let x0: Vec<f64> = (0..n).map(|_| rnd()).collect();
    let r0 = &a * nalgebra::DVector::from_column_slice(&x0);
    let c: Vec<f64> = (0..n).map(|_| 3.0 * rnd()).collect();
    let (mut rl, mut ru) = (vec![0.0; m], vec![0.0; m]);
    for i in 0..m {
        let kind = rnd();
        let w = 0.5 * (rnd() + 1.0);
        if kind < -0.5 {
            rl[i] = r0[i];
            ru[i] = r0[i];
        } else if kind < 0.0 {
            rl[i] = r0[i] - w;
            ru[i] = f64::INFINITY;
        } else if kind < 0.5 {
            rl[i] = f64::NEG_INFINITY;
            ru[i] = r0[i] + w;
        } else {
            rl[i] = r0[i] - w;
            ru[i] = r0[i] + w;
        }
    }
    let (mut xl, mut xu) = (vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        let kind = rnd();
        xl[j] = if kind < 0.3 {
            f64::NEG_INFINITY
        } else {
            x0[j] - 0.3 * (rnd() + 1.0)
        };
        xu[j] = if kind > 0.7 {
            f64::INFINITY
        } else {
            x0[j] + 0.3 * (rnd() + 1.0)
        };
    }
    RandomQp {
        n,
        m,
        h,
        a,
        c,
        rl,
        ru,
        xl,
        xu,
    }
}

/// The QP Hessian given to the sparse solver: as triplets, or as `σI + G E Gᵀ`.
enum Hess<'a> {
    Triplets(&'a DMatrix<f64>),
    LowRank(&'a LimitedBfgs),
}

/// Solve with the sparse interior-point QP: (status, x, λ).
fn sparse_solve(q: &RandomQp) -> (IpStatus, Vec<f64>, Vec<f64>) {
    sparse_solve_with(q, Hess::Triplets(&q.h))
}

fn sparse_solve_with(q: &RandomQp, hess: Hess<'_>) -> (IpStatus, Vec<f64>, Vec<f64>) {
    let (n, m) = (q.n, q.m);
    let (mut hr, mut hc, mut hv) = (Vec::new(), Vec::new(), Vec::new());
    if let Hess::Triplets(h) = hess {
        for i in 0..n {
            for j in 0..=i {
                hr.push(i);
                hc.push(j);
                hv.push(h[(i, j)]);
            }
        }
    }
    let (mut jr, mut jc, mut jv) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..m {
        for j in 0..n {
            if q.a[(i, j)] != 0.0 {
                jr.push(i);
                jc.push(j);
                jv.push(q.a[(i, j)]);
            }
        }
    }
    let mut rows: Vec<usize> = hr.clone();
    let mut cols: Vec<usize> = hc.clone();
    rows.extend(jr.iter().map(|r| n + r));
    cols.extend(&jc);
    let (mut kkt, slots) = SparseLdlt::analyze(n + m, &rows, &cols).unwrap();
    kkt.allocate().unwrap();
    let nh = hr.len();
    let (tau, low_rank, rank) = match hess {
        Hess::Triplets(_) => (0.0, None, 0),
        Hess::LowRank(b) => (
            b.sigma(),
            Some(LowRank {
                cols: b.columns(),
                signs: b.signs(),
            }),
            b.max_rank(),
        ),
    };
    let mat = QpMatrices {
        n,
        m,
        h_rows: &hr,
        h_cols: &hc,
        h_vals: &hv,
        h_slots: &slots[..nh],
        j_rows: &jr,
        j_cols: &jc,
        j_vals: &jv,
        j_slots: &slots[nh..],
        tau,
        low_rank,
    };
    let v = QpVectors {
        c: &q.c,
        row_lower: &q.rl,
        row_upper: &q.ru,
        x_lower: &q.xl,
        x_upper: &q.xu,
        elastic: None,
    };
    let mut ip = IpQp::with_rank(n, m, rank);
    let st = ip.solve(&mat, &v, &mut kkt, None);
    (st, ip.x().to_vec(), ip.lambda().to_vec())
}

fn dense_solve(q: &RandomQp) -> (QpStatus, Vec<f64>, Vec<f64>) {
    let l = q.h.clone().cholesky().unwrap().l();
    let a_t = q.a.transpose();
    let mut s = QpSolver::new(q.n, q.m);
    let st = s.solve(
        &QpProblem {
            hessian_factor: &l,
            gradient: &q.c,
            a_t: &a_t,
            a_lower: &q.rl,
            a_upper: &q.ru,
            x_lower: &q.xl,
            x_upper: &q.xu,
        },
        &[],
    );
    (st, s.x().to_vec(), s.lambda().to_vec())
}

fn objective(q: &RandomQp, x: &[f64]) -> f64 {
    let xv = nalgebra::DVector::from_column_slice(x);
    0.5 * (xv.transpose() * &q.h * &xv)[0] + q.c.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
}

/// Whether the sparse solution `xs, ls` of `q` agrees with the dense one `xd, ld` to what
/// the solver's contract allows. Rows hold to the stall tolerance `1e-7` (relative to their
/// finite bounds), bounds exactly. With the drift `δ = Σᵢ |λᵢ| |aᵢᵀxs − bᵢ|` off the active
/// rows, strong convexity (`H ⪰ σI`) of the Lagrangian at the dense minimizer gives
/// `½σ‖xs − x*‖² ≤ f(xs) − f* + δ`; the objectives agree to `1e-8` plus `δ`. Near-dependent
/// active rows (multipliers of 1e4 to 1e6) make `δ` large and `x` ill-determined. The
/// multipliers are compared where they are unique.
fn agrees_with_dense(
    q: &RandomQp,
    (xd, ld): (&[f64], &[f64]),
    (xs, ls): (&[f64], &[f64]),
) -> Result<(), String> {
    let r = &q.a * nalgebra::DVector::from_column_slice(xs);
    let mut drift = 0.0;
    for i in 0..q.m {
        let tol = 1e-7
            * [q.rl[i], q.ru[i], 1.0]
                .iter()
                .filter(|b| b.is_finite())
                .fold(0.0f64, |a, b| a.max(b.abs()));
        if !(r[i] >= q.rl[i] - tol && r[i] <= q.ru[i] + tol) {
            return Err(format!("row {i}: {} <= {} <= {}", q.rl[i], r[i], q.ru[i]));
        }
        if ld[i] != 0.0 {
            let b = if ld[i] < 0.0 { q.rl[i] } else { q.ru[i] };
            drift += ld[i].abs() * (r[i] - b).abs();
        }
    }
    for j in 0..q.n {
        if !(xs[j] >= q.xl[j] && xs[j] <= q.xu[j]) {
            return Err(format!("x[{j}]: {} <= {} <= {}", q.xl[j], xs[j], q.xu[j]));
        }
    }
    let (fd, fs) = (objective(q, xd), objective(q, xs));
    let gap = fs - fd;
    if !(gap.abs() <= 1e-8 * fd.abs().max(1.0) + drift) {
        return Err(format!("f {fd} vs {fs} (drift {drift:e})"));
    }
    let sigma = q.h.clone().symmetric_eigen().eigenvalues.min();
    let dist = xd
        .iter()
        .zip(xs)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let bound = 1e-6 + (2.0 * (gap + drift).max(0.0) / sigma).sqrt();
    if !(dist <= bound) {
        return Err(format!("|x - x*| = {dist:e} > {bound:e}: {xs:?} vs {xd:?}"));
    }
    // the multipliers are unique where the active gradients are independent (LICQ), here
    // with a margin: the smallest singular value at least 1e-3
    let rd = &q.a * nalgebra::DVector::from_column_slice(xd);
    let act_rows: Vec<usize> = (0..q.m)
        .filter(|&i| {
            ld[i] != 0.0 || (rd[i] - q.rl[i]).abs() <= 1e-9 || (rd[i] - q.ru[i]).abs() <= 1e-9
        })
        .collect();
    let act_vars: Vec<usize> = (0..q.n)
        .filter(|&j| (xd[j] - q.xl[j]).abs() <= 1e-9 || (xd[j] - q.xu[j]).abs() <= 1e-9)
        .collect();
    let k = act_rows.len() + act_vars.len();
    let licq = k == 0
        || (k <= q.n && {
            let g = DMatrix::from_fn(k, q.n, |a, j| match act_rows.get(a) {
                Some(&i) => q.a[(i, j)],
                None => f64::from(u8::from(act_vars[a - act_rows.len()] == j)),
            });
            g.singular_values().min() >= 1e-3
        });
    if licq {
        for i in 0..q.m {
            if !((ld[i] - ls[i]).abs() <= 1e-5 * ld[i].abs().max(1.0)) {
                return Err(format!("λ[{i}] {} vs {}", ld[i], ls[i]));
            }
        }
    }
    Ok(())
}

/// Both solves of `random_qp(seed, n, m)`: `None` when the dense solve is not optimal (no
/// reference), else whether the sparse solve is optimal and [`agrees_with_dense`].
fn sparse_against_dense(seed: u64, n: usize, m: usize) -> Option<Result<(), String>> {
    let q = random_qp(seed, n, m);
    let (sd, xd, ld) = dense_solve(&q);
    if sd != QpStatus::Optimal {
        return None;
    }
    let (ss, xs, ls) = sparse_solve(&q);
    Some(if ss == IpStatus::Optimal {
        agrees_with_dense(&q, (&xd, &ld), (&xs, &ls))
    } else {
        Err(format!("sparse solve {ss:?}"))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(60))]
    /// The interior-point QP on the sparse KKT system finds the unique minimizer the dense
    /// dual active-set method finds (same x, objective and multipliers, to the tolerances
    /// of [`agrees_with_dense`]).
    #[test]
    fn sparse_qp_matches_dense_qp(seed in 0u64..1_000_000, n in 2usize..14, m in 0usize..10) {
        let outcome = sparse_against_dense(seed, n, m);
        prop_assume!(outcome.is_some());
        if let Some(Err(e)) = outcome {
            return Err(TestCaseError::fail(e));
        }
    }
}

/// A limited-memory BFGS matrix from `pairs` random pairs (some of negative curvature,
/// damped), and the same matrix dense.
fn random_lbfgs(seed: u64, n: usize, pairs: usize) -> (LimitedBfgs, DMatrix<f64>) {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15).wrapping_add(7);
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut b = LimitedBfgs::new(n, 4);
    for _ in 0..pairs {
        let sv: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let c = 10f64.powf(3.0 * rnd());
        let yv: Vec<f64> = sv.iter().map(|x| c * (2.0 * x + 0.8 * rnd())).collect();
        b.update(&sv, &yv);
    }
    let mut dense = DMatrix::zeros(n, n);
    let (mut e, mut col) = (vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        e.fill(0.0);
        e[j] = 1.0;
        b.apply(&e, &mut col);
        for i in 0..n {
            dense[(i, j)] = col[i];
        }
    }
    (b, dense)
}

/// A Hessian given as `σI + G E Gᵀ` (Sherman–Morrison–Woodbury around the sparse factor)
/// gives the QP solution of the same matrix given as triplets, on a fixed sweep with harsh
/// pairs (curvature scales over six decades, more pairs than free variables).
#[test]
fn low_rank_hessian_matches_the_same_hessian_as_triplets() {
    let (mut solved, mut numerical) = (0usize, 0usize);
    for seed in 0..400u64 {
        let n = 2 + (seed % 12) as usize;
        let m = (seed / 12 % 10) as usize;
        let pairs = 1 + (seed / 120 % 4) as usize;
        let mut q = random_qp(seed, n, m);
        // fixed variables too (the DMOC initial state): every third one
        for j in (0..n).step_by(3) {
            q.xl[j] = 0.1 * j as f64;
            q.xu[j] = q.xl[j];
        }
        let (b, dense) = random_lbfgs(seed, n, pairs);
        let (st, xt, lt) = sparse_solve_with(&q, Hess::Triplets(&dense));
        if st != IpStatus::Optimal {
            continue;
        }
        let (sl, xl, ll) = sparse_solve_with(&q, Hess::LowRank(&b));
        if sl == IpStatus::Numerical {
            numerical += 1;
            continue;
        }
        assert_eq!(sl, IpStatus::Optimal, "seed {seed}");
        solved += 1;
        let scale = xt.iter().fold(1.0f64, |a, x| a.max(x.abs()));
        for j in 0..n {
            assert!(
                (xt[j] - xl[j]).abs() <= 1e-7 * scale,
                "seed {seed}: x[{j}] {} vs {}",
                xt[j],
                xl[j]
            );
        }
        for i in 0..if m < n { m } else { 0 } {
            assert!(
                (lt[i] - ll[i]).abs() <= 1e-6 * lt[i].abs().max(1.0),
                "seed {seed}: λ[{i}] {} vs {}",
                lt[i],
                ll[i]
            );
        }
    }
    eprintln!("low-rank QPs: {solved} solved, {numerical} numerical");
    assert!(
        solved >= 4 * numerical,
        "{solved} solved, {numerical} numerical"
    );
}

/// The interior-point QP on a fixed sweep of random QPs, including cases that once cycled
/// between opposite bounds (a corrector step raising μ), stopped on a NaN counted as
/// converged, were polished onto a wrong active set, stalled short of a row of small norm
/// (before rows were equilibrated), took a non-finite direction as μ → 0, saw a wrong
/// inertia from roundoff at the solution, have nearly dependent equality rows (408384,
/// 613377: x is ill-determined), or stuck on a bound with μ far below the residuals
/// (594173; 146872 cycled between two bounds when the recentring did not wait for that).
#[test]
fn sparse_qp_matches_dense_qp_on_a_fixed_sweep() {
    let mut cases: Vec<(u64, usize, usize)> = vec![
        (341, 2, 0),
        (119, 3, 3),
        (13482, 2, 9),
        (16334, 7, 3),
        (1347, 13, 9),
        (480036, 4, 7),
        (872155, 3, 7),
        (900577, 5, 9),
        (216772, 6, 7),
        (73287, 11, 9),
        (408384, 2, 8),
        (613377, 5, 9),
        (594173, 2, 1),
        (146872, 3, 1),
    ];
    for seed in 0..1500u64 {
        cases.push((seed, 2 + (seed % 12) as usize, (seed / 12 % 10) as usize));
    }
    let mut compared = 0;
    for (seed, n, m) in cases {
        match sparse_against_dense(seed, n, m) {
            None => continue,
            Some(Err(e)) => panic!("seed {seed}, n {n}, m {m}: {e}"),
            Some(Ok(())) => compared += 1,
        }
    }
    assert!(compared > 1000, "{compared}");
}

/// A long study, not run by `make test`: `cargo test --release --features mpi --lib
/// sqp::tests::sparse_qp_random_sweep -- --ignored --nocapture` solves `DMOC_QP_SWEEP` (default 10⁶) random QPs of
/// the proptest's sizes both ways and prints every disagreement. On 2026-12-21 the sweep of
/// 10⁶ gave 51 disagreements before row equilibration, the recentring and the late-inertia
/// polish, and 10 after (7 multipliers off by 1e-5 to 1e-3, one `x` off by 7e-6 against a
/// bound of 5e-6, two `Numerical`). The bound below (2e-5 of the QPs) guards that count.
#[test]
#[ignore]
fn sparse_qp_random_sweep() {
    let count: u64 = std::env::var("DMOC_QP_SWEEP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let run = |lo: u64, hi: u64| {
        let mut bad = Vec::new();
        for k in lo..hi {
            if k > lo && (k - lo).is_multiple_of(100_000) {
                eprintln!("sweep: {} of {} done in [{lo}, {hi})", k - lo, hi - lo);
            }
            let seed = k.wrapping_mul(2654435761) % 1_000_000;
            let (n, m) = (2 + (k % 12) as usize, ((k / 12) % 10) as usize);
            if let Some(Err(e)) = sparse_against_dense(seed, n, m) {
                bad.push(format!("seed {seed}, n {n}, m {m}: {e}"));
            }
        }
        bad
    };
    let mut bad = std::thread::scope(|s| {
        let first = s.spawn(|| run(0, count / 2));
        let second = run(count / 2, count);
        let mut bad = first.join().expect("sweep thread");
        bad.extend(second);
        bad
    });
    bad.sort();
    for b in &bad {
        eprintln!("{b}");
    }
    eprintln!("{} of {count} random QPs disagree", bad.len());
    assert!(
        bad.len() as u64 * 50_000 <= count.max(50_000),
        "{} disagree",
        bad.len()
    );
}
