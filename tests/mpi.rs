//! Distributed runs (issue 13): `mpirun -n 2 dmoc pareto …` gives the front of one process,
//! for the mean and for a measure that needs every sample's value (CVaR), and a rank killed
//! mid-run ends the run with an error naming it, front.json intact and resumable under
//! another number of ranks. Needs the `mpi` feature (`make test` enables it) and OpenMPI's
//! `mpirun`; without either every test says so and returns.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const DMOC: &str = env!("CARGO_BIN_EXE_dmoc");

/// Why these tests cannot run here, if they cannot.
fn unavailable() -> Option<String> {
    if !dmoc::sampling::AVAILABLE {
        return Some("dmoc was built without the `mpi` feature (make test enables it)".into());
    }
    match Command::new("mpirun").arg("--version").output() {
        Ok(o) if o.status.success() => None,
        _ => Some("no mpirun on PATH (install openmpi-bin: scripts/deps.sh)".into()),
    }
}

macro_rules! require_mpi {
    () => {
        if let Some(why) = unavailable() {
            eprintln!("note: skipping the MPI test: {why}");
            return;
        }
    };
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dmoc-mpi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn mpirun(ranks: usize) -> Command {
    let mut c = Command::new("mpirun");
    c.args([
        "--allow-run-as-root",
        "--oversubscribe",
        "--bind-to",
        "none",
        "-n",
    ])
    .arg(ranks.to_string())
    .arg(DMOC);
    c
}

/// `dmoc pareto ARGS --out DIR` on `ranks` ranks (1: a plain process, no launcher), one
/// thread each (`--no-figures` unless ARGS has `--figures`, which is not passed on).
fn pareto(ranks: usize, args: &[&str], dir: &Path) -> Output {
    let figures = args.contains(&"--figures");
    let args: Vec<&str> = args.iter().copied().filter(|a| *a != "--figures").collect();
    let mut c = if ranks == 1 {
        Command::new(DMOC)
    } else {
        mpirun(ranks)
    };
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RAYON_NUM_THREADS", "1")
        .args(["pareto", "--quiet", "--out"])
        .arg(dir)
        .args(if figures {
            &[][..]
        } else {
            &["--no-figures"][..]
        })
        .args(args)
        .output()
        .unwrap()
}

fn front_of(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("front.json")).unwrap()).unwrap()
}

/// The deterministic point and the Pareto points without their times.
fn points(v: &serde_json::Value) -> (serde_json::Value, Vec<serde_json::Value>) {
    let strip = |p: &serde_json::Value| {
        let mut p = p.clone();
        if let Some(o) = p.as_object_mut() {
            o.retain(|k, _| !k.contains("time") && k != "elapsed_s");
        }
        p
    };
    (
        strip(&v["deterministic"]),
        v["points"].as_array().unwrap().iter().map(strip).collect(),
    )
}

/// Largest relative difference of the numbers of two JSON values of the same shape.
fn max_rel_diff(a: &serde_json::Value, b: &serde_json::Value) -> f64 {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() / x.abs().max(y.abs()).max(1e-300)
        }
        (Array(x), Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .map(|(x, y)| max_rel_diff(x, y))
            .fold(0.0, f64::max),
        (Object(x), Object(y)) if x.len() == y.len() => x
            .iter()
            .map(|(k, v)| y.get(k).map_or(f64::INFINITY, |w| max_rel_diff(v, w)))
            .fold(0.0, f64::max),
        _ if a == b => 0.0,
        _ => f64::INFINITY,
    }
}

fn same_front_on_one_and_two_ranks(name: &str, args: &[&str]) {
    let (d1, d2) = (out_dir(&format!("{name}-1")), out_dir(&format!("{name}-2")));
    let one = pareto(1, args, &d1);
    assert!(
        one.status.success(),
        "{}",
        String::from_utf8_lossy(&one.stderr)
    );
    let two = pareto(2, args, &d2);
    assert!(
        two.status.success(),
        "{}",
        String::from_utf8_lossy(&two.stderr)
    );
    let (f1, f2) = (front_of(&d1), front_of(&d2));
    assert_eq!(f1["ranks"], 1);
    assert_eq!(f2["ranks"], 2);
    let t = &f2["timing"];
    assert!(t["distributed_evaluations"].as_u64().unwrap() > 0, "{t}");
    assert!(
        t["communication_per_evaluation_s"].as_f64().unwrap() > 0.0,
        "{t}"
    );
    let (p1, p2) = (points(&f1), points(&f2));
    assert!(!p1.1.is_empty(), "{name}: no points");
    let a = serde_json::to_value(&p1).unwrap();
    let b = serde_json::to_value(&p2).unwrap();
    let rel = max_rel_diff(&a, &b);
    assert!(
        rel <= 1e-12,
        "{name}: the fronts differ by {rel:e} (relative)"
    );
    // the sums run in one fixed tree for any number of ranks: the very same numbers
    assert_eq!(a, b, "{name}: two ranks differ from one in the last bits");
    // figures: the final-state clouds come from every rank's samples
    let mut svgs = 0;
    for e in std::fs::read_dir(&d1).unwrap().flatten() {
        let name_svg = e.file_name();
        if name_svg.to_string_lossy().ends_with(".svg") {
            svgs += 1;
            let other = std::fs::read(d2.join(&name_svg)).unwrap_or_default();
            assert!(
                std::fs::read(e.path()).unwrap() == other,
                "{name}: {} differs on two ranks",
                name_svg.to_string_lossy()
            );
        }
    }
    assert_eq!(
        svgs >= 5,
        args.contains(&"--figures"),
        "{name}: {svgs} figures"
    );
    let _ = std::fs::remove_dir_all(&d1);
    let _ = std::fs::remove_dir_all(&d2);
}

#[test]
fn the_arm_front_on_two_ranks_is_the_front_of_one_process() {
    require_mpi!();
    same_front_on_one_and_two_ranks("arm", &["--points", "4", "--figures"]);
}

#[test]
fn a_cvar_front_on_two_ranks_is_the_front_of_one_process() {
    require_mpi!();
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems/two_link.toml"),
    )
    .unwrap();
    assert!(text.contains("[pareto]\n"));
    // Smoothing 0.002: at 0.0005 the first reference-point solve (Ipopt's L-BFGS on a nearly
    // nonsmooth CVaR, about 2000 passes) succeeds or ends in a failed restoration depending on
    // the last bits of the gradients (it flipped with a change of the adjoint's operation
    // order); this test is about one and two ranks giving the same front, not about that solve.
    let text = text.replace(
        "[pareto]\n",
        "[pareto]\nmeasure = { kind = \"cvar\", beta = 0.8, smoothing = 0.002 }\n",
    );
    let file = std::env::temp_dir().join(format!("dmoc-mpi-cvar-{}.toml", std::process::id()));
    std::fs::write(&file, text).unwrap();
    same_front_on_one_and_two_ranks("cvar", &[file.to_str().unwrap(), "--points", "2"]);
    let _ = std::fs::remove_file(&file);
}

/// The pid of rank `rank` of the run writing into `dir` (its command line names `dir`).
fn rank_pid(rank: usize, dir: &Path) -> Option<u32> {
    let want = format!("OMPI_COMM_WORLD_RANK={rank}");
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        if !String::from_utf8_lossy(&cmd).contains(dir.to_str()?) {
            continue;
        }
        let env = std::fs::read(e.path().join("environ")).unwrap_or_default();
        if env.split(|b| *b == 0).any(|v| v == want.as_bytes()) {
            return Some(pid);
        }
    }
    None
}

/// The paper's 30-point front on two ranks (one thread each) into `dir`, with `env` set,
/// returned once its first point is saved (stderr piped, for the error of a failed rank).
fn paper_front_on_two_ranks(dir: &Path, env: &[(&str, &str)]) -> Child {
    let mut cmd = mpirun(2);
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RAYON_NUM_THREADS", "1")
        .args([
            "pareto",
            "--no-figures",
            "--quiet",
            "--points",
            "30",
            "--out",
        ])
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().unwrap();
    let json = dir.join("front.json");
    let t0 = Instant::now();
    while !json.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no front.json after 2 minutes"
        );
        if let Some(s) = child.try_wait().unwrap() {
            panic!("the run ended ({s}) before its first point");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

fn wait_with_deadline(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    None
}

#[test]
fn a_killed_rank_ends_the_run_with_an_error_and_front_json_intact() {
    require_mpi!();
    let dir = out_dir("kill");
    let mut child = paper_front_on_two_ranks(&dir, &[]);
    let pid = rank_pid(1, &dir).expect("rank 1 runs");
    let killed = Instant::now();
    let status = Command::new("kill").args(["-9", &pid.to_string()]).status();
    assert!(status.unwrap().success());
    let Some(status) = wait_with_deadline(&mut child, Duration::from_secs(30)) else {
        let _ = child.kill();
        panic!("the run did not end within 30 s of killing rank 1");
    };
    let took = killed.elapsed();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "a run with a killed rank succeeded");
    assert!(
        err.contains("rank 1") && err.contains("signal 9"),
        "the error does not say which rank died: {err}"
    );
    eprintln!("killed rank 1: the run ended after {took:?}");
    // every finished point is intact, and the run resumes on one process
    let saved = front_of(&dir);
    let n = saved["points"].as_array().unwrap().len();
    assert!(n >= 1);
    let out = Command::new(DMOC)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["pareto", "--no-figures", "--quiet", "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "resume: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let done = front_of(&dir);
    assert_eq!(done["complete"], true);
    assert_eq!(done["ranks"], 1);
    let pts = done["points"].as_array().unwrap();
    assert!(pts.len() >= n);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 27: a rank stopped by SIGSTOP used to hang the run for ever (rank 0 spinning in a
/// blocking receive). Now rank 0 gives up after the reply deadline (here its floor,
/// `DMOC_MPI_TIMEOUT_S = 3`) with an error naming the rank, a non-zero status, every rank
/// ended and front.json valid.
#[test]
fn a_stopped_rank_ends_the_run_within_the_deadline_with_an_error_naming_it() {
    require_mpi!();
    let dir = out_dir("stop");
    let floor = 3.0;
    let mut child = paper_front_on_two_ranks(&dir, &[("DMOC_MPI_TIMEOUT_S", &floor.to_string())]);
    let pid = rank_pid(1, &dir).expect("rank 1 runs").to_string();
    let stopped = Instant::now();
    assert!(Command::new("kill")
        .args(["-STOP", &pid])
        .status()
        .unwrap()
        .success());
    // the deadline is max(floor, 10 × the longest sweep): sweeps here take milliseconds
    let bound = Duration::from_secs(60);
    let Some(status) = wait_with_deadline(&mut child, bound) else {
        // the old behaviour: a hung run; leave nothing behind
        let _ = Command::new("kill").args(["-KILL", &pid]).status();
        let _ = child.kill();
        let _ = child.wait();
        panic!("the run did not end within {bound:?} of stopping rank 1");
    };
    let took = stopped.elapsed();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    eprintln!("stopped rank 1: the run ended after {took:?} (floor {floor} s)");
    assert!(!status.success(), "a run with a stopped rank succeeded");
    assert!(
        err.contains("rank 1 did not answer"),
        "the error does not name the stopped rank: {err}"
    );
    assert!(
        took >= Duration::from_secs_f64(floor * 0.9),
        "gave up before the floor: {took:?}"
    );
    // no rank is left behind (the launcher killed the stopped one)
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists()
            || std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .is_ok_and(|s| s.contains(") Z ")),
        "rank 1 (pid {pid}) is still there"
    );
    let saved = front_of(&dir);
    assert!(!saved["points"].as_array().unwrap().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 27: `dmoc solve` under `mpirun -n 2` solved twice, printed twice and both ranks
/// wrote the .sol. Now rank 0 alone runs it.
#[test]
fn solve_under_mpirun_runs_once() {
    require_mpi!();
    let dir = out_dir("solve");
    std::fs::create_dir_all(&dir).unwrap();
    let nl = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nl/cute/hs055.nl");
    let sol = dir.join("hs055.sol");
    let out = mpirun(2)
        .arg("solve")
        .arg(&nl)
        .arg("--sol")
        .arg(&sol)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(sol.exists(), "no .sol written");
    // the summary names the status once
    let n = text.matches("status").count();
    assert!(
        n >= 1 && text.lines().count() == one_rank_lines(&nl),
        "printed {n} status words over {} lines (one process prints {}):\n{text}",
        text.lines().count(),
        one_rank_lines(&nl)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Lines `dmoc solve FILE` prints without a launcher.
fn one_rank_lines(nl: &Path) -> usize {
    let out = Command::new(DMOC).arg("solve").arg(nl).output().unwrap();
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout).lines().count()
}

/// Issue 27: under mpirun the progress carried the terminal's `ESC[2K` redraws into
/// redirected output (OpenMPI gives its ranks a pseudo-terminal).
#[test]
fn progress_under_mpirun_has_no_terminal_redraws() {
    require_mpi!();
    let dir = out_dir("redraw");
    let out = mpirun(2)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RAYON_NUM_THREADS", "1")
        .args(["pareto", "--no-figures", "--points", "2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("deterministic DMOC solution") && text.contains("point   2/2"),
        "no progress lines: {text}"
    );
    assert!(
        !text.contains('\x1b') && !text.contains('\r'),
        "terminal redraws in redirected output: {text:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
