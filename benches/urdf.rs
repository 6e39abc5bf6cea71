//! Benchmark of the URDF systems (not a test): `cargo bench --bench urdf [-- quick]`,
//! committed as `bench/results/urdf.md`.
//!
//! Prints, measured in one run:
//! - for the 7-DOF Panda (`tests/data/urdf/panda_arm7.urdf`, fingers fixed) at seeded random
//!   states: the discrete Lagrangian's slot derivatives `D₁L_d, D₂L_d, D₁₁, D₁₂, D₂₁, D₂₂`
//!   (`vi::ld_blocks`, what one Newton iteration of the integrator needs), the Lagrangian's
//!   derivatives alone (`lagrangian_derivatives`) and the generic AD route they replaced
//!   (`derivatives_by_ad` contracted), side by side with Pinocchio's `computeAllTerms` (and
//!   `crba`) at the same states, timed by `scripts/pinocchio_timing.py` in a child process,
//!   alternating round by round; Pinocchio is run by `$DMOC_PINOCCHIO_PYTHON` (default
//!   `python3`), skipped with a note when it cannot be started;
//! - one evaluation `F + ∇F` (adjoint) of the Panda front's objectives
//!   (`problems/panda_reach.toml`) at the deterministic optimum, per sample, 1 and 2 threads.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{ocp_of, samples_of};
use dmoc::app;
use dmoc::mechanics::urdf::{UrdfOptions, UrdfSystem};
use dmoc::mechanics::{derivatives_by_ad, LagDerivs, LagrangianSystem};
use dmoc::objectives::{Evaluation, Level};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};
use dmoc::urdf::Robot;
use dmoc::vi::ld_blocks;

const N: usize = 7;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// Seconds per call of `f`, the best of 5 batches of `reps` calls (as the Python side).
fn best_of(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..5)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() / reps as f64
        })
        .fold(f64::INFINITY, f64::min)
}

/// A small deterministic generator (uniform in [−1, 1)).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

struct Pinocchio {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    version: String,
}

impl Pinocchio {
    fn start(urdf: &Path) -> Result<Self, String> {
        let python = std::env::var("DMOC_PINOCCHIO_PYTHON").unwrap_or_else(|_| "python3".into());
        let mut child = Command::new(&python)
            .arg(root().join("scripts/pinocchio_timing.py"))
            .arg(urdf)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run `{python}`: {e}"))?;
        let stdin = child.stdin.take().expect("piped");
        let mut stdout = BufReader::new(child.stdout.take().expect("piped"));
        let mut line = String::new();
        stdout.read_line(&mut line).map_err(|e| e.to_string())?;
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.first() != Some(&"ready") || words.get(1) != Some(&"7") {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            let _ = child.wait();
            return Err(format!(
                "`{python} scripts/pinocchio_timing.py` did not start (set DMOC_PINOCCHIO_PYTHON to a Python with `pin`): {}",
                err.lines().last().unwrap_or(line.trim())
            ));
        }
        Ok(Pinocchio {
            version: words.get(2).unwrap_or(&"?").to_string(),
            child,
            stdin,
            stdout,
        })
    }

    /// `(computeAllTerms, crba, empty call)` seconds per call at `(q, v)`.
    fn time(&mut self, reps: usize, q: &[f64; N], v: &[f64; N]) -> [f64; 3] {
        let mut line = format!("{reps}");
        for x in q.iter().chain(v) {
            line.push_str(&format!(" {x:e}"));
        }
        writeln!(self.stdin, "{line}").expect("pinocchio_timing.py stdin");
        let mut out = String::new();
        self.stdout
            .read_line(&mut out)
            .expect("pinocchio_timing.py stdout");
        let t: Vec<f64> = out
            .split_whitespace()
            .map(|w| w.parse().expect("a number from pinocchio_timing.py"))
            .collect();
        [t[0], t[1], t[2]]
    }
}

impl Drop for Pinocchio {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin);
        let _ = self.child.wait();
    }
}

fn slot_derivatives(quick: bool) {
    let urdf = root().join("tests/data/urdf/panda_arm7.urdf");
    let sys = UrdfSystem::new(
        Robot::load(&urdf).unwrap(),
        &UrdfOptions {
            frame: Some("panda_hand_tcp".into()),
            payload: 0.5,
            ..Default::default()
        },
    )
    .unwrap();
    let p = sys.nominal_params().to_vec();
    let h = 0.02;
    let mut rng = Lcg(21);
    let states: Vec<([f64; N], [f64; N])> = (0..if quick { 4 } else { 10 })
        .map(|_| {
            (
                std::array::from_fn(|_| 2.5 * rng.next()),
                std::array::from_fn(|_| 2.0 * rng.next()),
            )
        })
        .collect();
    let rounds = if quick { 3 } else { 7 };
    let reps = if quick { 200 } else { 1000 };
    let mut pin = Pinocchio::start(&urdf);
    if let Err(e) = &pin {
        println!("note: Pinocchio skipped: {e}\n");
    }
    // per round: mean over the states of each timing
    let mut rows: Vec<[f64; 6]> = Vec::new();
    for _ in 0..rounds {
        let mut acc = [0.0; 6];
        for (c, v) in &states {
            let a: [f64; N] = std::array::from_fn(|i| c[i] - 0.5 * h * v[i]);
            let b: [f64; N] = std::array::from_fn(|i| c[i] + 0.5 * h * v[i]);
            acc[0] += best_of(reps, || {
                std::hint::black_box(ld_blocks(&sys, &a, &b, h, &p));
            });
            acc[1] += best_of(reps, || {
                std::hint::black_box(LagrangianSystem::<N>::lagrangian_derivatives(
                    &sys, c, v, &p,
                ));
            });
            acc[2] += best_of(reps / 20 + 1, || {
                std::hint::black_box(LagDerivs::from_mech(&derivatives_by_ad(&sys, c, &p), v));
            });
            acc[3] += best_of(reps, || {
                std::hint::black_box(LagrangianSystem::<N>::mass_matrix(&sys, c, &p));
            });
            if let Ok(pin) = &mut pin {
                let t = pin.time(reps, c, v);
                acc[4] += t[0];
                acc[5] += t[1];
            }
        }
        rows.push(acc.map(|x| x / states.len() as f64));
    }
    let col = |k: usize| median(rows.iter().map(|r| r[k]).collect());
    let us = |x: f64| format!("{:.2}", x * 1e6);
    println!(
        "## Panda (7 DOF) slot derivatives vs Pinocchio\n\n{} random states (q, q̇), {rounds} rounds \
         alternating dmoc and Pinocchio; each figure is the best of 5 batches of {reps} calls, \
         averaged over the states, median over the rounds (µs per call).\n",
        states.len()
    );
    println!("| what | µs per call |\n|---|---|");
    println!(
        "| dmoc `vi::ld_blocks` (D₁L_d, D₂L_d and the four D_ij blocks: one VI Newton iteration) | {} |",
        us(col(0))
    );
    println!(
        "| dmoc `lagrangian_derivatives` (L_q, L_v, L_qq, L_qv, M; recursive) | {} |",
        us(col(1))
    );
    println!(
        "| dmoc generic AD route it replaced (`derivatives_by_ad`, contracted) | {} |",
        us(col(2))
    );
    println!("| dmoc mass matrix (CRBA, f64) | {} |", us(col(3)));
    match &pin {
        Ok(p) => {
            println!(
                "| Pinocchio {} `computeAllTerms` (from Python) | {} |",
                p.version,
                us(col(4))
            );
            println!(
                "| Pinocchio {} `crba` (from Python) | {} |",
                p.version,
                us(col(5))
            );
            let ratios: Vec<f64> = rows.iter().map(|r| r[0] / r[4]).collect();
            let (lo, hi) = ratios
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            println!(
                "\nratio `ld_blocks` / `computeAllTerms`: **{:.1}x** (median over rounds; range {lo:.1}–{hi:.1}; target < 20x). \
                 The AD route was {:.0}x. Pinocchio's figures include the Python binding's call and \
                 argument conversion (not separated; an empty Python lambda costs {:.2} µs), so \
                 the C++ alone is faster than shown.\n",
                median(ratios),
                col(2) / col(4),
                // measured once more for the note
                pin_empty(&mut pin, reps, &states[0]) * 1e6
            );
        }
        Err(_) => println!(),
    }
}

fn pin_empty(pin: &mut Result<Pinocchio, String>, reps: usize, s: &([f64; N], [f64; N])) -> f64 {
    match pin {
        Ok(p) => p.time(reps, &s.0, &s.1)[2],
        Err(_) => f64::NAN,
    }
}

fn front_evaluation(quick: bool) {
    let file = root().join("problems/panda_reach.toml");
    let pf = ProblemFile::load(&file).unwrap();
    let det = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    let u = det.controls_flat();
    let model = app::build(&pf).unwrap();
    let samples = samples_of(&pf).unwrap();
    let reps = if quick { 5 } else { 21 };
    println!(
        "## Panda front: one F + ∇F per sample\n\n`problems/panda_reach.toml`: {} samples, {} intervals, {} controls; \
         F + ∇F (J1, J2 = E|r|² and their adjoint gradients) at the deterministic optimum, median of {reps} runs.\n",
        samples.len(),
        pf.ocp.intervals,
        u.len()
    );
    println!("| threads | F + ∇F [ms] | per sample [ms] |\n|---|---|---|");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let t = pool.install(|| {
            let mut obj = model.objectives(&samples);
            let mut out = Evaluation::new(obj.num_controls());
            obj.evaluate(&u, Level::Gradient, &mut out).unwrap();
            median(
                (0..reps)
                    .map(|_| {
                        let t = Instant::now();
                        obj.evaluate(&u, Level::Gradient, &mut out).unwrap();
                        t.elapsed().as_secs_f64()
                    })
                    .collect(),
            )
        });
        println!(
            "| {threads} | {:.2} | {:.3} |",
            t * 1e3,
            t * 1e3 / samples.len() as f64
        );
    }
    println!();
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("# URDF systems: speed\n");
    println!(
        "Made by `cargo bench --bench urdf{}` (`benches/urdf.rs`) with \
         `DMOC_PINOCCHIO_PYTHON` set to a Python with Pinocchio; {cores} cores, shared with \
         other work, so times are noisy; both sides were measured in this one run.\n",
        if quick { " -- quick" } else { "" }
    );
    slot_derivatives(quick);
    front_evaluation(quick);
}
