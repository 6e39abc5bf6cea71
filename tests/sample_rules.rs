//! Sample rules: polynomial exactness of the Gauss, tensor and Smolyak rules against moments
//! computed independently (adaptive Simpson on the density), and the convergence rates of
//! quasi-Monte Carlo and Monte Carlo on a smooth integrand.

mod common;
use common::samples_of;
use dmoc::uncertainty::{Distribution, SampleRule, UncertainParameter, UncertaintySpec};

/// Adaptive Simpson quadrature of `f` on `[a, b]` to absolute tolerance `tol`.
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    #[allow(clippy::too_many_arguments)]
    fn rec(
        f: &dyn Fn(f64) -> f64,
        a: f64,
        b: f64,
        fa: f64,
        fm: f64,
        fb: f64,
        whole: f64,
        tol: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        let delta = left + right - whole;
        if depth == 0 || delta.abs() <= 15.0 * tol {
            left + right + delta / 15.0
        } else {
            rec(f, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1)
                + rec(f, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1)
        }
    }
    // start from 16 panels so narrow peaks are seen
    let n = 16;
    let h = (b - a) / n as f64;
    (0..n)
        .map(|k| {
            let (x0, x1) = (a + h * k as f64, a + h * (k + 1) as f64);
            let (f0, fm, f1) = (f(x0), f(0.5 * (x0 + x1)), f(x1));
            rec(
                f,
                x0,
                x1,
                f0,
                fm,
                f1,
                (x1 - x0) / 6.0 * (f0 + 4.0 * fm + f1),
                tol / n as f64,
                40,
            )
        })
        .sum()
}

/// `E[g(t)]` for the standardized variable `t = (x − c)/h` of `d`, by adaptive Simpson.
fn expect(d: &Distribution, g: &dyn Fn(f64) -> f64) -> f64 {
    let (lo, up) = d.bounds();
    let (c, h) = (0.5 * (lo + up), 0.5 * (up - lo));
    let z = simpson(
        &|x| d.density(x),
        lo,
        up,
        1e-15 * d.density(c).max(1.0) * (up - lo),
    );
    let scale = d.density(c).max(1.0) * (up - lo);
    simpson(&|x| g((x - c) / h) * d.density(x), lo, up, 1e-15 * scale) / z
}

fn dists() -> Vec<Distribution> {
    vec![
        // the paper's lengths
        Distribution::TruncatedNormal {
            mean: 1.0,
            sigma: 0.001,
            lower: 0.995,
            upper: 1.005,
        },
        // strongly asymmetric cut
        Distribution::TruncatedNormal {
            mean: 0.2,
            sigma: 0.5,
            lower: -1.0,
            upper: 1.5,
        },
        Distribution::Uniform {
            lower: 2.0,
            upper: 5.0,
        },
    ]
}

fn spec(rule: SampleRule, dists: &[Distribution], nodes: &[usize]) -> UncertaintySpec {
    UncertaintySpec {
        rule,
        level: None,
        count: None,
        seed: None,
        parameters: dists
            .iter()
            .zip(nodes)
            .enumerate()
            .map(|(i, (d, &n))| UncertainParameter {
                name: format!("p{i}"),
                distribution: *d,
                nodes: n,
            })
            .collect(),
    }
}

fn standardize(d: &Distribution, x: f64) -> f64 {
    let (lo, up) = d.bounds();
    (x - 0.5 * (lo + up)) / (0.5 * (up - lo))
}

#[test]
fn gauss_rules_are_exact_to_degree_2n_minus_1_for_their_density() {
    for d in dists() {
        for n in 1..=7 {
            let u = spec(SampleRule::Gauss, &[d], &[n]);
            let (x, w) = u.rule_nodes();
            assert_eq!(w.len(), n);
            for k in 0..=2 * n {
                let rule: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(x, w)| w * standardize(&d, x[0]).powi(k as i32))
                    .sum();
                let exact = expect(&d, &|t| t.powi(k as i32));
                let size = expect(&d, &|t| t.abs().powi(k as i32));
                let err = (rule - exact).abs() / size;
                if k < 2 * n {
                    assert!(
                        err < 1e-10,
                        "{d:?} n {n} degree {k}: relative error {err:e}"
                    );
                } else {
                    // degree 2n is not integrated exactly (the error is ‖πₙ‖² > 0)
                    assert!(
                        err > 1e-6,
                        "{d:?} n {n} degree {k}: error {err:e} suspiciously small"
                    );
                }
            }
        }
    }
}

#[test]
fn tensor_gauss_rule_is_exact_per_component_degree() {
    let ds = dists();
    let (nodes, d2) = ([2usize, 3], [ds[1], ds[2]]);
    let u = spec(SampleRule::Gauss, &d2, &nodes);
    let (x, w) = u.rule_nodes();
    assert_eq!(w.len(), 6);
    for a in 0..=4 {
        for b in 0..=6 {
            let rule: f64 = x
                .iter()
                .zip(&w)
                .map(|(x, w)| {
                    w * standardize(&d2[0], x[0]).powi(a) * standardize(&d2[1], x[1]).powi(b)
                })
                .sum();
            let exact = expect(&d2[0], &|t| t.powi(a)) * expect(&d2[1], &|t| t.powi(b));
            let size = expect(&d2[0], &|t| t.abs().powi(a)) * expect(&d2[1], &|t| t.abs().powi(b));
            let err = (rule - exact).abs() / size;
            // (odd powers of the symmetric uniform component vanish in rule and integral)
            let exact_expected = (a <= 3 && b <= 5) || b % 2 == 1;
            assert_eq!(err < 1e-10, exact_expected, "x^{a} y^{b}: error {err:e}");
        }
    }
}

/// All multi-indices of `d` components with total degree `≤ deg`.
fn monomials(d: usize, deg: usize) -> Vec<Vec<usize>> {
    if d == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for a in 0..=deg {
        for mut rest in monomials(d - 1, deg - a) {
            rest.insert(0, a);
            out.push(rest);
        }
    }
    out
}

#[test]
fn smolyak_rule_is_exact_to_total_degree_2l_plus_1() {
    let ds = dists();
    let d3 = [ds[0], ds[1], ds[2]];
    // independent 1-D moments, up to the degree needed
    let max_deg: i32 = 2 * 3 + 2;
    let moments: Vec<Vec<(f64, f64)>> = d3
        .iter()
        .map(|d| {
            (0..=max_deg)
                .map(|k| (expect(d, &|t| t.powi(k)), expect(d, &|t| t.abs().powi(k))))
                .collect()
        })
        .collect();
    for level in 0..=3usize {
        let mut u = spec(SampleRule::Smolyak, &d3, &[0, 0, 0]);
        u.level = Some(level);
        u.validate(&["p0", "p1", "p2"]).unwrap();
        let (x, w) = u.rule_nodes();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-13);
        let rule_of = |alpha: &[usize]| -> (f64, f64, f64) {
            let r: f64 = x
                .iter()
                .zip(&w)
                .map(|(x, w)| {
                    w * (0..3)
                        .map(|k| standardize(&d3[k], x[k]).powi(alpha[k] as i32))
                        .product::<f64>()
                })
                .sum();
            let exact: f64 = (0..3).map(|k| moments[k][alpha[k]].0).product();
            let size: f64 = (0..3).map(|k| moments[k][alpha[k]].1).product();
            (r, exact, size)
        };
        for alpha in monomials(3, 2 * level + 1) {
            let (r, exact, size) = rule_of(&alpha);
            assert!(
                (r - exact).abs() < 1e-10 * size,
                "level {level} x^{alpha:?}: {r} vs {exact}"
            );
        }
        // one degree more in a single component is not exact
        let (r, exact, size) = rule_of(&[0, 2 * level + 2, 0]);
        assert!(
            (r - exact).abs() > 1e-6 * size,
            "level {level}: degree 2l+2 exact?"
        );
    }
}

/// Least-squares slope of `log err` against `log n`.
fn slope(ns: &[usize], errs: &[f64]) -> f64 {
    let xs: Vec<f64> = ns.iter().map(|&n| (n as f64).ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let (mx, my) = (
        xs.iter().sum::<f64>() / xs.len() as f64,
        ys.iter().sum::<f64>() / ys.len() as f64,
    );
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

/// Smooth separable integrand `g(t₁) g(t₂)` (standardized coordinates) and its exact mean.
fn integrand(d: &[Distribution], x: &[f64]) -> f64 {
    let g = |t: f64| (0.7 * t).exp() + t * t;
    g(standardize(&d[0], x[0])) * g(standardize(&d[1], x[1]))
}

fn exact_mean(d: &[Distribution]) -> f64 {
    let g = |t: f64| (0.7 * t).exp() + t * t;
    expect(&d[0], &g) * expect(&d[1], &g)
}

#[test]
fn quasi_monte_carlo_converges_at_about_first_order() {
    let ds = dists();
    let d2 = [ds[1], ds[2]];
    let exact = exact_mean(&d2);
    let ns: Vec<usize> = (4..=14).map(|m| 1usize << m).collect();
    for rule in [SampleRule::Halton, SampleRule::Sobol] {
        let errs: Vec<f64> = ns
            .iter()
            .map(|&n| {
                let mut u = spec(rule, &d2, &[0, 0]);
                u.count = Some(n);
                let (x, w) = u.rule_nodes();
                let m: f64 = x.iter().zip(&w).map(|(x, w)| w * integrand(&d2, x)).sum();
                (m - exact).abs() / exact
            })
            .collect();
        let s = slope(&ns, &errs);
        // N⁻¹ (log N)² in 2-D: observed slopes near −1; Monte Carlo would give −0.5
        assert!(
            (-1.4..=-0.8).contains(&s),
            "{rule:?}: slope {s}, errors {errs:?}"
        );
        assert!(errs.last().unwrap() < &1e-3, "{rule:?}: errors {errs:?}");
    }
}

#[test]
fn monte_carlo_converges_at_half_order() {
    let ds = dists();
    let d2 = [ds[2], ds[1]];
    let exact = exact_mean(&d2);
    let ns: Vec<usize> = (5..=11).map(|m| 1usize << m).collect();
    let seeds = 24u64;
    let rms: Vec<f64> = ns
        .iter()
        .map(|&n| {
            let s2: f64 = (0..seeds)
                .map(|seed| {
                    let mut u = spec(SampleRule::MonteCarlo, &d2, &[0, 0]);
                    u.count = Some(n);
                    u.seed = Some(seed);
                    let (x, w) = u.rule_nodes();
                    let m: f64 = x.iter().zip(&w).map(|(x, w)| w * integrand(&d2, x)).sum();
                    (m - exact).powi(2)
                })
                .sum();
            (s2 / seeds as f64).sqrt() / exact
        })
        .collect();
    let s = slope(&ns, &rms);
    assert!(
        (-0.65..=-0.35).contains(&s),
        "slope {s}, rms errors {rms:?}"
    );
}

#[test]
fn problem_file_sections_parse_and_are_checked() {
    let base = dmoc::problem_file::TWO_LINK_TOML;
    let sm = base.replace("rule = \"grid\"", "rule = \"smolyak\"\nlevel = 2");
    let pf = dmoc::problem_file::ProblemFile::parse(&sm, "t").unwrap();
    let s = samples_of(&pf).unwrap();
    // 2-D Smolyak level 2 of symmetric rules: 1 + 2·2 + 2·... distinct nodes, fewer than 34²
    assert!(s.len() < 20 && (s.weights.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    let sob = base.replace("rule = \"grid\"", "rule = \"sobol\"\ncount = 64");
    let pf = dmoc::problem_file::ProblemFile::parse(&sob, "t").unwrap();
    assert_eq!(samples_of(&pf).unwrap().len(), 64);
    // missing count / misplaced level are refused
    let bad = base.replace("rule = \"grid\"", "rule = \"halton\"");
    assert!(dmoc::problem_file::ProblemFile::parse(&bad, "t").is_err());
    let bad = base.replace("rule = \"grid\"", "rule = \"grid\"\nlevel = 3");
    assert!(dmoc::problem_file::ProblemFile::parse(&bad, "t").is_err());
}
