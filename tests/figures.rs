//! The figures of `dmoc pareto` for a short front on a small sample grid.

use std::path::PathBuf;

mod common;
use common::{front_of, problem_of, samples_of};
use dmoc::moo::FrontMethod;
use dmoc::moo::FrontState;
use dmoc::problem_file::ProblemFile;
use dmoc::report::figures::{self, marked_points};
use dmoc::solver::SolverKind;

/// The robot arm on a `nodes × nodes` grid with a front of (up to) `points` points.
fn small_front(nodes: usize, points: usize) -> (ProblemFile, FrontState) {
    let mut pf = ProblemFile::builtin().unwrap();
    for p in &mut pf.uncertainty.as_mut().unwrap().parameters {
        p.nodes = nodes;
    }
    let mut pareto = pf.pareto.clone().unwrap_or_default();
    pareto.points = points;
    pf.pareto = Some(pareto);
    let kind = SolverKind::Ipopt;
    let settings = pf.solver.settings(kind).unwrap();
    let state = front_of(&pf, FrontMethod::ReferencePoint, kind, &settings).unwrap();
    (pf, state)
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dmoc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn a_short_front_gives_all_figures_with_their_labels() {
    let (pf, state) = small_front(5, 4);
    assert_eq!(state.samples, samples_of(&pf).unwrap().len());
    assert!(state.points.len() >= 3, "{} points", state.points.len());

    let [pp1, pp2, pp3] = marked_points(&state).unwrap();
    let det = &state.deterministic;
    let dom = |i: usize| state.points[i].j1 <= det.j1 && state.points[i].j2 <= det.j2;
    if (0..state.points.len()).any(dom) {
        assert!(dom(pp1), "PP1 dominates the deterministic point");
    }
    let effort = |i: usize| state.points[i].j1;
    assert!(effort(pp1) <= effort(pp2) && effort(pp2) <= effort(pp3));
    assert!(state.points.iter().all(|p| p.j1 <= effort(pp3)));

    let out = scratch_dir("figures");
    let data = problem_of(&pf).figure_data(&state).unwrap();
    let files = figures::write_all(&state, &data, &out).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            figures::FIG1,
            figures::FIG2,
            figures::FIG3_FRONT,
            figures::FIG3_TRAJECTORIES,
            figures::FIG4,
            figures::FIG5
        ]
    );
    let expect: [&[&str]; 6] = [
        &["Probability P", "L1", "L2", "5 × 5 nodes"],
        &[
            "tip x (m)",
            "tip velocity y (m/s)",
            "deterministic",
            "goal state",
        ],
        &[
            "J1: control effort",
            "J2: mean squared",
            "PP1",
            "PP2",
            "PP3",
            "deterministic DMOC",
        ],
        &["time t (s)", "PP1: tip x (solid)", "PP3", "goal at t_f"],
        &[
            "(a) PP1",
            "(d) PP2",
            "(f) PP3: final tip velocities",
            "tip y (m)",
        ],
        &["Controls u(t)", "u1 (N m)", "u2 (N m)", "time t (s)"],
    ];
    for (f, labels) in files.iter().zip(expect) {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(text.starts_with("<svg"), "{} is no SVG", f.display());
        assert!(
            text.trim_end().ends_with("</svg>"),
            "{} is cut",
            f.display()
        );
        for l in labels {
            assert!(text.contains(l), "{} lacks {l:?}", f.display());
        }
    }
    // the clouds show every sample: 25 per panel, six panels
    let fig4 = std::fs::read_to_string(&files[4]).unwrap();
    assert!(fig4.matches("<circle").count() >= 6 * 25);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn figures_refuse_a_front_of_another_sample_set() {
    let pf = ProblemFile::builtin().unwrap();
    let (_, state) = small_front(3, 1);
    let err = problem_of(&pf).figure_data(&state).unwrap_err();
    assert!(err.to_string().contains("samples"), "{err}");
}

/// Issue 29, item 6: the limits of a motion in its figures — the elbow's position limit
/// dashed in its panel of the trajectories, the controls over time with their bounds dashed.
#[test]
fn the_figures_draw_the_position_limits_and_the_control_bounds() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("problems/two_link_symbolic.toml"))
        .unwrap()
        .replace("nodes = 34", "nodes = 5")
        .replace("points = 36", "points = 3")
        .replace(
            "q_guess =",
            "q_upper = [inf, 2.6]\nu_lower = [-60, -60]\nu_upper = [60, 18]\nq_guess =",
        );
    let p = dmoc::Problem::from_toml(&text, "arm.toml").unwrap();
    let state = p.front(FrontMethod::ReferencePoint).unwrap();
    let data = p.figure_data(&state).unwrap();
    assert_eq!(data.trajectory_limits[1], (f64::NEG_INFINITY, 2.6));
    assert!(data.trajectory_limits[0].1.is_infinite());
    assert_eq!(data.control_bounds, [(-60.0, 60.0), (-60.0, 18.0)]);
    assert_eq!(data.controls.len(), 3);
    assert_eq!(data.controls[0].values.len(), 19);
    assert_eq!(data.controls[0].t.len(), 20);
    let out = scratch_dir("figure-limits");
    let files = figures::write_all(&state, &data, &out).unwrap();
    let read = |name: &str| {
        let f = files.iter().find(|f| f.ends_with(name)).unwrap();
        std::fs::read_to_string(f).unwrap()
    };
    let traj = read(figures::FIG3_TRAJECTORIES);
    // (an SVG text element holds its text on a line of its own)
    assert_eq!(
        traj.matches("\nlimit of t2 (rad)\n").count(),
        1,
        "t2's limit, labelled"
    );
    assert!(!traj.contains("limit of t1"), "t1 has none");
    let controls = read(figures::FIG5);
    // u2's bound 18 is near its controls (up to about 16 N m) and drawn; ±60 are far away
    // and are not (they would squeeze the controls flat)
    assert_eq!(controls.matches("\nbound\n").count(), 1);
    std::fs::remove_dir_all(&out).unwrap();
}
