//! Issue 30: homotopy classes of the deterministic problem (`dmoc classes`), the global
//! deterministic solution (`dmoc ocp --global`), the notice of a better class, the global
//! front (`dmoc pareto --global`) and the errors of bad class input.

mod common;

use std::path::{Path, PathBuf};

use common::{dmoc, output_text, tmp_dir};
use dmoc::Problem;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn problem_path(name: &str) -> PathBuf {
    root().join("problems").join(name)
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", output_text(out));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", output_text(out)))
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

/// The issue's table: the paper's class (J1 50.7533, the file's guess), the elbow turned the
/// other way (37.1763, the best), the other inverse-kinematics branch (108.3708) and the
/// shoulder wound once (106.9765); the same JSON for 1 and 3 threads.
#[test]
fn the_arm_has_the_four_classes_of_the_table_whatever_the_threads() {
    let file = problem_path("two_link_symbolic.toml");
    let run = |threads: &str| {
        dmoc()
            .args(["classes", file.to_str().unwrap(), "--json"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap()
    };
    let (one, three) = (run("1"), run("3"));
    assert_eq!(
        String::from_utf8_lossy(&one.stdout),
        String::from_utf8_lossy(&three.stdout),
        "the classes depend on the thread count"
    );
    let v = json_of(&one);
    let classes = v["classes"].as_array().unwrap();
    let j1: Vec<f64> = classes.iter().map(|c| c["J1"].as_f64().unwrap()).collect();
    for want in [37.1763465, 50.7533146, 108.3707772, 106.9764785] {
        assert!(
            j1.iter().any(|&j| close(j, want, 1e-6)),
            "no class with J1 {want}: {j1:?}"
        );
    }
    assert!(
        j1.windows(2).all(|w| w[0] <= w[1]),
        "not sorted by J1: {j1:?}"
    );
    assert!(close(j1[0], 37.1763465, 1e-6), "best {}", j1[0]);
    let best = &classes[0];
    assert!(close(
        best["J2_at_deterministic"].as_f64().unwrap(),
        2.286e-3,
        1e-3
    ));
    assert!(close(best["q_final"][1].as_f64().unwrap(), -3.98966, 1e-4));
    let file_class = &classes[v["file_class"].as_u64().unwrap() as usize];
    assert!(close(file_class["J1"].as_f64().unwrap(), 50.7533146, 1e-6));
    assert!(close(
        file_class["J2_at_deterministic"].as_f64().unwrap(),
        3.054e-2,
        1e-3
    ));
    for c in classes {
        assert!(c["starts"].as_u64().unwrap() >= 1);
        assert!(["optimal", "acceptable"].contains(&c["status"].as_str().unwrap()));
    }
}

#[test]
fn ocp_global_solves_the_best_class_and_plain_ocp_names_it() {
    let file = problem_path("two_link_symbolic.toml");
    let f = file.to_str().unwrap();
    let v = json_of(
        &dmoc()
            .args(["ocp", f, "--global", "--json"])
            .output()
            .unwrap(),
    );
    assert!(close(v["J1"].as_f64().unwrap(), 37.1763465, 1e-6), "{v}");
    assert_eq!(v["status"], "optimal");
    assert!(v["class"].as_str().unwrap().starts_with("1 of "), "{v}");
    let plain = dmoc().args(["ocp", f]).output().unwrap();
    let text = String::from_utf8_lossy(&plain.stdout);
    assert!(plain.status.success(), "{}", output_text(&plain));
    assert!(text.contains("J1             50.7533"), "{text}");
    let notice: Vec<&str> = text.lines().filter(|l| l.starts_with("notice:")).collect();
    assert_eq!(notice.len(), 1, "{text}");
    assert!(
        notice[0].contains("J1 37.1763") && notice[0].contains("--global"),
        "{text}"
    );
    // the pendulum's file guess is its best class: no notice
    let p = dmoc()
        .args(["ocp", problem_path("pendulum.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(p.status.success(), "{}", output_text(&p));
    assert!(!String::from_utf8_lossy(&p.stdout).contains("notice:"));
}

/// A problem file's text with `[ocp] q_guess` set to `q` (any `q_guess` line replaced).
fn with_guess(text: &str, q: &[f64]) -> String {
    let list: Vec<String> = q.iter().map(|v| format!("{v:?}")).collect();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("q_guess"))
        .collect();
    kept.join("\n").replacen(
        "\n[ocp]\n",
        &format!("\n[ocp]\nq_guess = [{}]\n", list.join(", ")),
        1,
    )
}

/// The best `J1` of `n` plain `dmoc ocp` solves, each from a seeded random `q_guess`
/// (every coordinate uniform within one turn of the file's guess), optimal motions only.
fn best_of_random_guesses(text: &str, origin: &str, n: usize) -> f64 {
    let problem = Problem::from_toml(text, origin).unwrap();
    let g = problem.model().guess_final();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut best = f64::INFINITY;
    for _ in 0..n {
        let q: Vec<f64> = g
            .iter()
            .map(|v| v + std::f64::consts::TAU * (2.0 * uniform() - 1.0))
            .collect();
        let r = Problem::from_toml(&with_guess(text, &q), origin)
            .unwrap()
            .ocp()
            .unwrap();
        if r.status.is_success() {
            best = best.min(r.j1);
        }
    }
    best
}

fn global_is_no_worse_than_random(text: &str, origin: &str) {
    let problem = Problem::from_toml(text, origin).unwrap();
    let report = problem.classes().unwrap();
    let global = report.best().expect("a class").j1;
    let random = best_of_random_guesses(text, origin, 50);
    println!(
        "{origin}: {} classes, global J1 {global:.6}, best of 50 random guesses {random:.6}",
        report.classes.len()
    );
    assert!(
        global <= random * (1.0 + 1e-6),
        "{origin}: the global solution J1 {global} is worse than a random guess's {random}"
    );
}

#[test]
fn global_beats_fifty_random_guesses_on_three_link() {
    let f = problem_path("three_link.toml");
    global_is_no_worse_than_random(&std::fs::read_to_string(&f).unwrap(), "three_link.toml");
}

#[test]
fn global_beats_fifty_random_guesses_on_the_pendulum() {
    let f = problem_path("pendulum.toml");
    global_is_no_worse_than_random(&std::fs::read_to_string(&f).unwrap(), "pendulum.toml");
}

#[test]
fn global_beats_fifty_random_guesses_on_a_urdf_arm() {
    let urdf = root().join("tests/data/urdf/ur5_arm3.urdf");
    let text = std::fs::read_to_string(problem_path("ur5_arm3_reach.toml"))
        .unwrap()
        .replace(
            "file = \"../tests/data/urdf/ur5_arm3.urdf\"",
            &format!("file = {:?}", urdf.display().to_string()),
        );
    assert!(
        text.contains(&urdf.display().to_string()),
        "the URDF path moved"
    );
    global_is_no_worse_than_random(&text, "ur5_arm3_reach.toml");
}

/// The global front of the arm (the built-in SQP keeps it short): a `classes` table, every
/// point with its class, the best class's front first, the paper's class's front dominated
/// by it, the cost per point of each class printed.
#[test]
fn the_global_front_dominates_the_paper_class() {
    let dir = tmp_dir("classes", "global");
    let file = problem_path("two_link_symbolic.toml");
    let global_run = |last: &str| {
        dmoc()
            .args([
                "pareto",
                file.to_str().unwrap(),
                "--global",
                "--classes",
                "2",
            ])
            .args([
                "--points",
                "6",
                "--solver",
                "sqp",
                "--no-figures",
                "--quiet",
                last,
            ])
            .arg(&dir)
            .output()
            .unwrap()
    };
    let out = global_run("--out");
    assert!(out.status.success(), "{}", output_text(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for class in ["class 1: 6 points", "class 3: 6 points"] {
        assert!(text.contains(class) && text.contains("per point"), "{text}");
    }
    let global: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("front.json")).unwrap()).unwrap();
    let classes = global["classes"].as_array().unwrap();
    assert!(classes.len() >= 4);
    assert_eq!(classes[0]["front"], "class-1");
    assert_eq!(classes[2]["front"], "class-3");
    assert!(close(classes[2]["J1"].as_f64().unwrap(), 50.7533146, 1e-6));
    let points = global["points"].as_array().unwrap();
    assert!(!points.is_empty());
    assert!(
        points.iter().all(|p| p["class"] == 0),
        "only the best class is kept"
    );
    let paper: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("class-3/front.json")).unwrap())
            .unwrap();
    let paper = paper["points"].as_array().unwrap();
    assert_eq!(paper.len(), 6);
    let f = |p: &serde_json::Value| [p["J1"].as_f64().unwrap(), p["J2"].as_f64().unwrap()];
    for p in paper {
        let [a, b] = f(p);
        assert!(
            points.iter().any(|g| f(g)[0] <= a && f(g)[1] <= b),
            "the paper-class point ({a}, {b}) is not weakly dominated by the global front"
        );
    }
    let removed = global["dominated_by_class"].as_array().unwrap();
    assert_eq!(removed.len(), 6);
    assert!(removed
        .iter()
        .all(|d| d["class"] == 2 && d["by_class"] == 0));
    // resumed class by class: both fronts are complete, nothing is solved again
    let again = global_run("--resume");
    assert!(again.status.success(), "{}", output_text(&again));
    let resumed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("front.json")).unwrap()).unwrap();
    assert_eq!(resumed["points"], global["points"]);
    // a global front is not resumed as a plain one
    let plain = dmoc()
        .args(["pareto", file.to_str().unwrap(), "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!plain.status.success());
    assert!(String::from_utf8_lossy(&plain.stderr).contains("--global --resume"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_class_input_is_named() {
    let file = problem_path("two_link_symbolic.toml");
    let f = file.to_str().unwrap();
    let dir = tmp_dir("classes", "bad");
    let run = |args: &[&str]| {
        let o = dmoc().args(args).output().unwrap();
        assert!(!o.status.success(), "{}", output_text(&o));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let d = dir.to_str().unwrap();
    assert!(run(&["pareto", f, "--global", "--classes", "0", "--out", d]).contains("--classes 0"));
    assert!(run(&["classes", f, "--starts", "0"]).contains("--starts 0"));
    assert!(run(&["ocp", f, "--global", "--starts", "0"]).contains("--starts 0"));
    // --classes without --global
    assert!(run(&["pareto", f, "--classes", "2", "--out", d]).contains("--global"));
    let text = std::fs::read_to_string(&file).unwrap();
    for (angles, want) in [
        (r#"angles = ["t1", "t9"]"#, "`t9` is not a coordinate"),
        (r#"angles = ["t1", "t1"]"#, "`t1` is listed twice"),
    ] {
        let bad = dir.join("bad.toml");
        let edited = text.replacen("angles = [\"t1\", \"t2\"]", angles, 1);
        assert_ne!(edited, text, "the file's angles line moved");
        std::fs::write(&bad, edited).unwrap();
        let e = run(&["classes", bad.to_str().unwrap()]);
        assert!(e.contains("system.angles") && e.contains(want), "{e}");
    }
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, format!("{text}\n[classes]\ntolerance = 2.0\n")).unwrap();
    assert!(run(&["classes", bad.to_str().unwrap()]).contains("classes.tolerance"));
    let _ = std::fs::remove_dir_all(&dir);
}
