//! Systems written in problem files (`kind = "lagrangian"`), any number of degrees of freedom:
//! the symbolic paper arm against the built-in one, the example problems (pendulum, n = 1;
//! three-link arm and double pendulum on a cart, n = 3) through DMOC, the derivative checker,
//! the adjoint and a front, and malformed problem files.

use dmoc::moo::FrontMethod;
use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{front_of, ocp_of, samples_of};
use dmoc::app;
use dmoc::moo::indicators::non_dominated;
use dmoc::nlp::{check_derivatives, CheckOptions, Status};
use dmoc::objectives::{Evaluation, Level};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

fn problem(name: &str) -> ProblemFile {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("problems")
        .join(format!("{name}.toml"));
    ProblemFile::load(&path).unwrap()
}

const EXAMPLES: [&str; 4] = [
    "pendulum",
    "three_link",
    "cart_double_pendulum",
    "two_link_symbolic",
];

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn the_symbolic_paper_arm_reproduces_the_built_in_arm() {
    let mut tight = SolverSettings::default();
    tight.set(SolverKind::Ipopt, "tol=1e-12").unwrap();
    let builtin = ProblemFile::builtin().unwrap();
    let symbolic = problem("two_link_symbolic");
    let a = ocp_of(&builtin, SolverKind::Ipopt, &tight, None).unwrap();
    let b = ocp_of(&symbolic, SolverKind::Ipopt, &tight, None).unwrap();
    assert_eq!(b.status, Status::Optimal);
    assert!(rel(b.j1, a.j1) < 1e-8, "J1 {} vs {}", b.j1, a.j1);
    // the whole 36-point front on the paper's 1156 samples
    let settings = SolverSettings::default();
    let fa = front_of(
        &builtin,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &settings,
    )
    .unwrap();
    let fb = front_of(
        &symbolic,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &settings,
    )
    .unwrap();
    assert_eq!(fa.points.len(), 36);
    assert_eq!(fb.points.len(), 36);
    assert!(rel(fb.deterministic.j2, fa.deterministic.j2) < 1e-8);
    let mut worst = rel(b.j1, a.j1);
    for p in &fa.points {
        let q = fb
            .points
            .iter()
            .find(|q| q.along == p.along)
            .expect("the same walk");
        worst = worst.max(rel(q.j1, p.j1)).max(rel(q.j2, p.j2));
        assert!(
            rel(q.j1, p.j1) < 1e-8 && rel(q.j2, p.j2) < 1e-8,
            "point {}: ({}, {}) vs ({}, {})",
            p.along,
            q.j1,
            q.j2,
            p.j1,
            p.j2
        );
    }
    eprintln!(
        "symbolic vs built-in arm: largest relative difference of J1 and the front {worst:.1e}"
    );
}

#[test]
fn examples_solve_with_exact_derivatives() {
    let bin = env!("CARGO_BIN_EXE_dmoc");
    for name in EXAMPLES {
        let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("problems")
            .join(format!("{name}.toml"));
        // dmoc ocp FILE --json: optimal, violation < 1e-9
        let out = Command::new(bin)
            .args(["ocp", file.to_str().unwrap(), "--json"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["status"], "optimal", "{name}");
        let viol = v["max_violation"].as_f64().unwrap();
        assert!(viol < 1e-9, "{name}: violation {viol}");

        // the transcription's Jacobian and Hessian against central differences
        let pf = problem(name);
        let model = app::build(&pf).unwrap();
        let mut nlp = model.transcription().unwrap();
        let n = nlp.num_variables();
        let mut x0 = vec![0.0; n];
        nlp.initial_point(&mut x0);
        let mut state = 3u64;
        let x: Vec<f64> = x0.iter().map(|v| v + 0.2 * lcg(&mut state)).collect();
        let r = check_derivatives(nlp.as_mut(), Some(&x), &CheckOptions::default()).unwrap();
        assert!(r.passed(), "{name}: {r}");
        assert!(r.jacobian.is_some() && r.hessian.is_some(), "{name}");

        // the adjoint gradient of the expected miss against central differences
        let det = model
            .solve_ocp(SolverKind::Ipopt, &SolverSettings::default(), None)
            .unwrap();
        let samples = samples_of(&pf).unwrap();
        let mut obj = model.objectives(&samples);
        let u = det.controls_flat();
        let mut ev = Evaluation::new(u.len());
        obj.evaluate(&u, Level::Gradient, &mut ev).unwrap();
        let grad = ev.grad_miss.clone();
        let gnorm = grad.iter().fold(0.0_f64, |a, g| a.max(g.abs()));
        let step = 1e-6 * u.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        let mut worst: f64 = 0.0;
        for i in (0..u.len()).step_by((u.len() / 12).max(1)) {
            let (mut up, mut um) = (u.clone(), u.clone());
            up[i] += step;
            um[i] -= step;
            obj.evaluate(&up, Level::Value, &mut ev).unwrap();
            let fp = ev.miss;
            obj.evaluate(&um, Level::Value, &mut ev).unwrap();
            let fd = (fp - ev.miss) / (2.0 * step);
            worst = worst.max((fd - grad[i]).abs() / gnorm);
        }
        assert!(
            worst < 1e-6,
            "{name}: adjoint vs central differences {worst:e}"
        );
    }
}

#[test]
fn examples_give_non_dominated_fronts() {
    for name in ["pendulum", "three_link", "cart_double_pendulum"] {
        let mut pf = problem(name);
        pf.pareto.as_mut().unwrap().points = 6;
        let s = front_of(
            &pf,
            FrontMethod::ReferencePoint,
            SolverKind::Ipopt,
            &SolverSettings::default(),
        )
        .unwrap();
        assert_eq!(s.points.len(), 6, "{name}");
        assert!(s.points.iter().all(|p| p.solved()), "{name}");
        let pts: Vec<[f64; 2]> = s.points.iter().map(|p| [p.j1, p.j2]).collect();
        assert_eq!(
            non_dominated(&pts).len(),
            pts.len(),
            "{name}: dominated points"
        );
        // the deterministic control is dominated, as for the paper's arm
        let det = &s.deterministic;
        assert!(
            s.points.iter().any(|p| p.j1 < det.j1 && p.j2 < det.j2),
            "{name}: no point dominates the deterministic one"
        );
    }
}

/// A problem-file text with `old` replaced by `new` (which must occur).
fn variant(base: &str, old: &str, new: &str) -> String {
    assert!(base.contains(old), "`{old}` is not in the base file");
    base.replacen(old, new, 1)
}

#[test]
fn malformed_problem_files_get_errors_naming_the_key() {
    let three = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems/three_link.toml"),
    )
    .unwrap();
    let arm = dmoc::problem_file::TWO_LINK_TOML;
    let mass01 = "\"(m2/2 + m3)*L1*L2*cos(a1 - a2)\", \"m3/2*L1*L3*cos(a1 - a3)\"],";
    let cases: Vec<(String, &str)> = vec![
        (
            variant(&three, "\"m3/3*L3^2\"", "\"m3/3*L4^2\""),
            "system.mass_matrix[2][2] = \"m3/3*L4^2\": column 6: unknown name `L4`",
        ),
        (
            variant(&three, "\"m3/3*L3^2\"", "\"m3/3*L3^\""),
            "system.mass_matrix[2][2]",
        ),
        (
            variant(&three, mass01, "\"(m2/2 + m3)*L1*L2*cos(a1 - a2)\"],"),
            "system.mass_matrix must be 3 × 3",
        ),
        (
            variant(
                &three,
                "[\"m3/2*L1*L3*cos(a1 - a3)\",        \"m3/2*L2*L3*cos(a2 - a3)\",",
                "[\"m3/2*L1*L3*sin(a1 - a3)\",        \"m3/2*L2*L3*cos(a2 - a3)\",",
            ),
            "system.mass_matrix is not symmetric",
        ),
        (
            variant(&three, "\"m3/3*L3^2\"", "\"-m3/3*L3^2\""),
            "system.mass_matrix is not positive definite at ocp.q0",
        ),
        (
            variant(&three, "potential = \"g*(", "potential = \"gg*("),
            "system.potential",
        ),
        (
            variant(&three, "[0, 0, 1]]", "[0, 0, \"a1\"]]"),
            "the input matrix may depend on parameters only",
        ),
        (
            variant(&three, "[0, 0, 1]]", "[0, 0]]"),
            "system.input_matrix must be 3 × m",
        ),
        (
            variant(
                &three,
                "\"L1*cos(a1) + L2*cos(a2) + L3*cos(a3)\",",
                "\"L1*cos(a1) + a4_dot\",",
            ),
            "ocp.terminal[0]",
        ),
        (
            variant(
                &three,
                "q0 = [-1.5707963267948966, -1.5707963267948966, -1.5707963267948966]",
                "q0 = [0.0, 0.0]",
            ),
            "ocp.q0 needs 3 entries (one per coordinate), found 2",
        ),
        (
            variant(&three, "q_guess = [1.0, ", "q_guess = [nan, "),
            "ocp.q_guess[0] = NaN is not a finite number",
        ),
        (
            variant(&three, "L1 = 1.0, L2", "L1 = inf, L2"),
            "system.parameters.L1 = inf is not a finite number",
        ),
        (
            variant(&three, "name = \"L3\"", "name = \"L9\""),
            "uncertain parameter `L9` is not a system parameter",
        ),
        (
            variant(&three, "name = \"L3\"", "name = \"L2\""),
            "uncertain parameter `L2` is listed twice",
        ),
        (
            variant(&three, "nodes = 3\n\n[pareto]", "nodez = 3\n\n[pareto]"),
            "unknown field `nodez`",
        ),
        (
            variant(
                &three,
                "coordinates = [\"a1\", \"a2\", \"a3\"]",
                "coordinates = [\"a1\", \"a2\", \"a1\"]",
            ),
            "the name `a1` is used twice",
        ),
        (
            variant(
                &three,
                "coordinates = [\"a1\", \"a2\", \"a3\"]",
                "coordinates = []",
            ),
            "at least one coordinate",
        ),
        (
            variant(&three, "t_final = 1.0", "t_final = 1e-12"),
            "outside the supported step range",
        ),
        (
            variant(arm, "gravity = 9.81", "gravity = nan"),
            "system.gravity = NaN is not a finite number",
        ),
        (
            variant(arm, "masses = [1.0, 1.0]", "masses = [1.0, -1.0]"),
            "system.masses[1] = -1 must be a positive finite number",
        ),
        (
            variant(arm, "sigma = 0.001", "sigma = 1e-300"),
            "[uncertainty]: the sample weights of rule Grid are not finite",
        ),
        (
            variant(arm, "step_along = 0.05", "step_along = 0"),
            "`pareto.step_along`: must be a positive finite number (got 0)",
        ),
        (
            variant(arm, "qdot0 = [0.0, 0.0]", "qdot0 = [0.0, inf]"),
            "ocp.qdot0[1] = inf is not a finite number",
        ),
        (
            variant(
                &three,
                "terminal = [",
                "q_final = [0.0, 0.0, 0.0]\nterminal = [",
            ),
            "give either ocp.terminal or ocp.q_final",
        ),
    ];
    assert!(cases.len() >= 15);
    let mut wrong = Vec::new();
    for (text, expected) in &cases {
        let err = ProblemFile::parse(text, "case.toml")
            .map_err(|e| e.to_string())
            .and_then(|pf| app::build(&pf).map(|_| ()).map_err(|e| e.to_string()))
            .and_then(|_| {
                let pf = ProblemFile::parse(text, "case.toml").unwrap();
                samples_of(&pf).map(|_| ()).map_err(|e| e.to_string())
            });
        match err {
            Ok(()) => wrong.push(format!("accepted a malformed file (expected {expected:?})")),
            Err(msg) if !msg.contains(expected) => {
                wrong.push(format!("expected {expected:?} in the message, got: {msg}"))
            }
            Err(msg) => eprintln!("{msg}"),
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

fn dmoc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dmoc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap()
}

/// n = 1 (pendulum) and n = 3 (double pendulum on a cart) through every `--method`, the
/// figures and `study`, from the command line. (The three-link arm runs every method too,
/// but its scalarizations need minutes: see ARCHITECTURE.md, "Front methods".)
#[test]
fn one_and_three_dof_run_every_method_figures_and_study() {
    for name in ["pendulum", "cart_double_pendulum"] {
        let file = format!("problems/{name}.toml");
        for m in dmoc::moo::FrontMethod::ALL {
            let dir =
                std::env::temp_dir().join(format!("dmoc-sys-{name}-{m}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            let figures = *m == dmoc::moo::FrontMethod::ReferencePoint;
            let mut args = vec!["pareto", &file, "--method", m.as_str(), "--points", "5"];
            args.extend(["--nsga2", "20,8", "--quiet", "--out", dir.to_str().unwrap()]);
            if !figures {
                args.push("--no-figures");
            }
            let out = dmoc(&args);
            assert!(
                out.status.success(),
                "{name} {m}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let s = dmoc::report::read_front_json(&dir.join("front.json")).unwrap();
            assert!(s.points.len() >= 4, "{name} {m}: {} points", s.points.len());
            let pts: Vec<[f64; 2]> = s.points.iter().map(|p| [p.j1, p.j2]).collect();
            assert_eq!(non_dominated(&pts).len(), pts.len(), "{name} {m}");
            if *m != dmoc::moo::FrontMethod::Nsga2 {
                assert!(s.points.iter().all(|p| p.solved()), "{name} {m}");
            }
            if figures {
                let svgs: Vec<_> = std::fs::read_dir(&dir)
                    .unwrap()
                    .filter_map(|e| e.ok())
                    .filter(|e| e.path().extension().is_some_and(|x| x == "svg"))
                    .collect();
                assert!(svgs.len() >= 3, "{name}: {} figures", svgs.len());
            }
            let _ = std::fs::remove_dir_all(&dir);
        }
        let md = std::env::temp_dir().join(format!("dmoc-sys-{name}-{}.md", std::process::id()));
        let out = dmoc(&[
            "study",
            &file,
            "--quick",
            "--points",
            "4",
            "--out",
            md.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{name} study: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let table = std::fs::read_to_string(&md).unwrap();
        let rows = table
            .lines()
            .filter(|l| l.starts_with("| gauss") || l.starts_with("| grid"))
            .count();
        assert!(rows >= 4, "{name} study: {rows} rule rows\n{table}");
        let _ = std::fs::remove_file(&md);
    }
}
