//! Issue 27, item 5: the run's deadline (`--max-time`) and SIGINT are looked at between two
//! groups of samples inside an evaluation, not only between two solver iterations. Before,
//! `--max-time 60` on a grid of 8·10⁶ samples ran 127 s and SIGINT on 10⁶ samples took 8.6 s:
//! one evaluation had to end first. The arm of `problems/two_link.toml` with its two link
//! lengths on a 1000 × 1000 grid (10⁶ samples) stands in for those grids: on one thread the
//! evaluation of the deterministic point alone takes about 20 s here (10 s on two), which is
//! how long both runs below took before (the first look at the deadline or the stop flag came
//! after it).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const DMOC: &str = env!("CARGO_BIN_EXE_dmoc");

/// `problems/two_link.toml` with `nodes` grid nodes per link length.
fn big_grid(name: &str, nodes: usize) -> (PathBuf, PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("problems/two_link.toml")).unwrap();
    assert_eq!(
        text.matches("nodes = 34").count(),
        2,
        "the grid of two_link.toml"
    );
    let text = text.replace("nodes = 34", &format!("nodes = {nodes}"));
    let tmp = std::env::temp_dir();
    let file = tmp.join(format!("dmoc-deadline-{name}-{}.toml", std::process::id()));
    std::fs::write(&file, text).unwrap();
    let out = tmp.join(format!("dmoc-deadline-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    (file, out)
}

#[test]
fn max_time_of_one_second_on_a_million_samples_ends_quickly_with_the_time_limit() {
    let (file, out) = big_grid("max-time", 1000);
    let t0 = Instant::now();
    let o = Command::new(DMOC)
        .env("RAYON_NUM_THREADS", "1")
        .args([
            "pareto",
            "--quiet",
            "--no-figures",
            "--max-time",
            "1",
            "--out",
        ])
        .arg(&out)
        .arg(&file)
        .output()
        .unwrap();
    let took = t0.elapsed();
    let err = String::from_utf8_lossy(&o.stderr);
    eprintln!("--max-time 1 on 10^6 samples: ended after {took:?}: {err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("stopped at --max-time 1") && err.contains("time limit"),
        "{err}"
    );
    // generous (1.2 s here), and below the one evaluation the run used to finish first
    assert!(took < Duration::from_secs(15), "{took:?}");
    // whatever was saved says why the run stopped
    if let Ok(text) = std::fs::read_to_string(out.join("front.json")) {
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["stop"], "time-limit");
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&file);
}

#[test]
fn sigint_during_an_evaluation_of_a_million_samples_stops_the_run_within_seconds() {
    let (file, out) = big_grid("sigint", 1000);
    let mut child = Command::new(DMOC)
        .env("RAYON_NUM_THREADS", "1")
        .args(["pareto", "--no-figures", "--out"])
        .arg(&out)
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the deterministic solve takes well under a second; the evaluation of its point about
    // 20 s
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run ended before SIGINT"
    );
    let sent = Instant::now();
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let limit = Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if sent.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("still running {limit:?} after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let took = sent.elapsed();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    eprintln!("SIGINT on 10^6 samples: ended after {took:?}: {err}");
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("stopped by SIGINT"), "{err}");
    // one group of 32 samples, plus saving (0.15 s here): far below the rest of the
    // evaluation the run used to finish first
    assert!(took < Duration::from_secs(5), "{took:?}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&file);
}
