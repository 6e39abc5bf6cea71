//! The Pareto front computed with the built-in SQP matches Ipopt's: the robot arm
//! with a 3 × 3 Gauss rule of the paper's length densities (9 samples instead of 1156; the
//! front's shape and its numerical behaviour are those of the full problem), 36 points.
//!
//! The walk makes every target depend on the previous point, so the fronts are compared
//! point by point at the same `along` position, relative in `J1` and `J2` — the measure of
//! the Must-show item ("within 1e-6 of Ipopt's").
//!
//! The front tolerance (`[pareto] tol`, the stationarity tolerance of every reference-point
//! solve) sets how accurate a front is, for either solver: at the file's default 1e-7 the
//! Ipopt and SQP fronts are each only within about 1.5e-6 of the converged front, and 2.0e-6
//! apart (on this rule as on the 1156-sample grid); at 3e-8 they are within 7e-7 of it and
//! 2.3e-7 apart. So the comparison runs at 3e-8 (`dmoc pareto -o tol=3e-8`).

mod common;
use common::front_of;
use dmoc::moo::FrontMethod;
use dmoc::moo::FrontState;
use dmoc::nlp::Status;
use dmoc::problem_file::{ProblemFile, TWO_LINK_TOML};
use dmoc::solver::{SolverKind, SolverSettings};

/// The built-in arm with 3 Gauss nodes per uncertain length and the front tolerance `tol`.
fn gauss3(tol: f64) -> ProblemFile {
    let text = TWO_LINK_TOML
        .replace("rule = \"grid\"", "rule = \"gauss\"")
        .replace("nodes = 34", "nodes = 3");
    let mut pf = ProblemFile::parse(&text, "gauss3").unwrap();
    pf.pareto.as_mut().unwrap().tol = tol;
    pf
}

fn front_by(pf: &ProblemFile, kind: SolverKind) -> FrontState {
    let state = front_of(
        pf,
        FrontMethod::ReferencePoint,
        kind,
        &SolverSettings::default(),
    )
    .unwrap_or_else(|e| panic!("{kind} front: {e}"));
    assert_eq!(state.samples, 9);
    state
}

/// Largest relative deviation of `(J1, J2)` at equal `along`; both fronts must have the
/// same positions.
fn deviation(a: &FrontState, b: &FrontState) -> f64 {
    let along = |s: &FrontState| s.points.iter().map(|p| p.along).collect::<Vec<_>>();
    assert_eq!(along(a), along(b), "the fronts have different positions");
    a.points
        .iter()
        .zip(&b.points)
        .map(|(p, q)| {
            let d1 = (p.j1 - q.j1).abs() / p.j1.abs();
            let d2 = (p.j2 - q.j2).abs() / p.j2.abs();
            d1.max(d2)
        })
        .fold(0.0, f64::max)
}

#[test]
fn sqp_front_matches_ipopt_front_to_1e_6() {
    let pf = gauss3(3e-8);
    let points = pf.pareto.as_ref().unwrap().points;
    assert_eq!(points, 36);
    let ipopt = front_by(&pf, SolverKind::Ipopt);
    let sqp = front_by(&pf, SolverKind::Sqp);
    for (name, s) in [("ipopt", &ipopt), ("sqp", &sqp)] {
        assert_eq!(s.points.len(), points, "{name}: {} points", s.points.len());
        let bad: Vec<_> = s
            .points
            .iter()
            .filter(|p| !matches!(p.status, Some(Status::Optimal | Status::Acceptable)))
            .map(|p| (p.along, p.status))
            .collect();
        assert!(bad.is_empty(), "{name}: points not solved: {bad:?}");
        // At 3e-8 a solve works at the evaluation noise of φ: the integrator's Newton
        // tolerance (1e-12 of the momenta) leaves J₂ noisy at about 1e-12 relative, i.e. φ at
        // about 1e-13, while the last Armijo decreases are of that size too. The SQP's line
        // search can then fail with stationarity between 3e-8 and its acceptable level 1e-6
        // ("no further progress"); that may happen at a point or two, not along the front.
        let acceptable: Vec<_> = s
            .points
            .iter()
            .filter(|p| p.status == Some(Status::Acceptable))
            .map(|p| p.along)
            .collect();
        eprintln!("{name}: acceptable (not optimal) at along {acceptable:?}");
        assert!(
            acceptable.len() <= 2,
            "{name}: {} points only acceptable: {acceptable:?}",
            acceptable.len()
        );
    }
    let dev = deviation(&ipopt, &sqp);
    eprintln!("largest relative deviation sqp vs ipopt: {dev:.2e}");
    assert!(dev <= 1e-6, "sqp front deviates from ipopt's by {dev:.2e}");
    // Both are within 1e-6 of the tightly converged front: the file's tolerance, not one
    // solver, sets the accuracy of the front.
    let reference = front_by(&gauss3(1e-10), SolverKind::Ipopt);
    for (name, s) in [("ipopt", &ipopt), ("sqp", &sqp)] {
        let dev = deviation(&reference, s);
        eprintln!("largest relative deviation {name} vs converged front: {dev:.2e}");
        assert!(
            dev <= 1e-6,
            "{name} front is {dev:.2e} from the converged one"
        );
    }
}

#[test]
fn pareto_option_tol_sets_the_front_tolerance() {
    // `-o tol=X` used to be replaced silently by `[pareto] tol` in the reference-point solves.
    let dir = std::env::temp_dir().join(format!("dmoc-sqp-front-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("gauss3.toml");
    let text = TWO_LINK_TOML
        .replace("rule = \"grid\"", "rule = \"gauss\"")
        .replace("nodes = 34", "nodes = 3");
    std::fs::write(&file, text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dmoc"))
        .arg("pareto")
        .arg(&file)
        .args([
            "--solver",
            "sqp",
            "--points",
            "3",
            "--no-figures",
            "-o",
            "tol=3e-8",
        ])
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let state = dmoc::report::read_front_json(&dir.join("out/front.json")).unwrap();
    assert_eq!(state.settings.tol, 3e-8);
    assert_eq!(state.points.len(), 3);
    let _ = std::fs::remove_dir_all(&dir);
}
