//! `dmoc bench ...`: benchmark and result-table commands for `.nl` files.
//!
//! - `dmoc bench nl FILE...`: read + derivative set-up time and per-evaluation time of the
//!   objective, gradient, constraints, Jacobian and Hessian of the Lagrangian.
//! - `dmoc bench table DIR`: solve every `.nl` file of a folder with one or more solvers and
//!   write a Markdown table (status, objective, iterations, time; comparison with a
//!   `fstar.csv` of published optima when present). A column is a solver with options of
//!   its own, `KIND[:key=value,…]` (e.g. `--solver sqp --solver sqp:hessian=bfgs`), and the
//!   table ends with how many of the first column's optimal files each other column solves
//!   to optimality.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;
use std::time::Instant;

use dmoc::nl::{self, NlOptions};
use dmoc::nlp::Nlp;
use dmoc::solver::SolverKind;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Set-up and per-evaluation times of the .nl tapes.
    Nl(NlArgs),
    /// Solve all .nl files of a folder and write a Markdown table.
    Table(TableArgs),
    /// Time one evaluation of the uncertain objectives (F, ∇F, Gauss–Newton) here, one
    /// process or distributed (bench/mpi.sh).
    Eval(super::bench_eval::EvalArgs),
}

#[derive(clap::Args)]
struct NlArgs {
    /// `.nl` files to time.
    files: Vec<PathBuf>,
    /// Minimum measuring time per quantity, seconds.
    #[arg(long, default_value_t = 0.5)]
    min_time: f64,
}

#[derive(clap::Args)]
struct TableArgs {
    /// Folder with `.nl` files (and optionally `fstar.csv`).
    dir: PathBuf,
    /// Solvers to run (repeatable), each `KIND` or `KIND:key=value[,key=value…]` with
    /// options for that column only (applied after the `--option`s).
    #[arg(long = "solver", default_value = "ipopt")]
    solvers: Vec<SolverSpec>,
    /// Option `key=value` for every solver that accepts it (repeatable).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Skip solvers other than Ipopt above this many variables.
    #[arg(long, default_value_t = 2000)]
    max_n_other: usize,
    /// Write the table here (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Wall-clock limit per solve in seconds (each solve runs as a `dmoc solve --json` child
    /// process, killed at the limit).
    #[arg(long, default_value_t = 300.0)]
    timeout: f64,
}

/// One column of the table: a solver and its own options.
#[derive(Debug, Clone)]
struct SolverSpec {
    kind: SolverKind,
    options: Vec<String>,
}

impl FromStr for SolverSpec {
    type Err = dmoc::Error;
    fn from_str(s: &str) -> Result<Self, dmoc::Error> {
        let (kind, opts) = s.split_once(':').unwrap_or((s, ""));
        let kind = SolverKind::from_str(kind.trim())?;
        let options: Vec<String> = opts
            .split(',')
            .map(str::trim)
            .filter(|o| !o.is_empty())
            .map(String::from)
            .collect();
        // check the options now, not once per file in the children
        let mut settings = dmoc::solver::SolverSettings::default();
        for o in &options {
            settings.set(kind, o)?;
        }
        Ok(SolverSpec { kind, options })
    }
}

impl std::fmt::Display for SolverSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.kind.as_str())?;
        for o in &self.options {
            write!(f, " {o}")?;
        }
        Ok(())
    }
}

/// What a child `dmoc solve --json` reported.
#[derive(serde::Deserialize)]
struct ChildReport {
    status: String,
    objective: f64,
    constraint_violation: f64,
    iterations: usize,
    time_s: f64,
}

enum Outcome {
    Solved(ChildReport),
    Timeout,
    Failed(String),
}

/// Solve `file` with `solver` in a child process with a wall-clock limit.
fn solve_child(
    exe: &Path,
    file: &Path,
    solver: SolverKind,
    options: &[String],
    timeout: f64,
) -> anyhow::Result<Outcome> {
    use std::process::{Command, Stdio};
    let mut cmd = Command::new(exe);
    cmd.arg("solve")
        .arg(file)
        .arg("--json")
        .arg("--solver")
        .arg(solver.as_str());
    for o in options {
        cmd.arg("--option").arg(o);
    }
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn()?;
    // Drain the pipes while waiting (a large `x` would otherwise block the child).
    let drain = |r: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            if let Some(mut r) = r {
                let _ = r.read_to_string(&mut s);
            }
            s
        })
    };
    let out_t = drain(
        child
            .stdout
            .take()
            .map(|r| Box::new(r) as Box<dyn std::io::Read + Send>),
    );
    let err_t = drain(
        child
            .stderr
            .take()
            .map(|r| Box::new(r) as Box<dyn std::io::Read + Send>),
    );
    let start = Instant::now();
    loop {
        if child.try_wait()?.is_some() {
            break;
        }
        if start.elapsed().as_secs_f64() > timeout {
            child.kill()?;
            child.wait()?;
            let _ = (out_t.join(), err_t.join());
            return Ok(Outcome::Timeout);
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let stdout = out_t.join().unwrap_or_default();
    let stderr = err_t.join().unwrap_or_default();
    match stdout
        .lines()
        .last()
        .map(serde_json::from_str::<ChildReport>)
    {
        Some(Ok(r)) => Ok(Outcome::Solved(r)),
        _ => Ok(Outcome::Failed(
            stderr.trim().replace('\n', " ").replace('|', "/"),
        )),
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    match a.what {
        What::Nl(a) => bench_nl(a),
        What::Table(a) => table(a),
        What::Eval(a) => super::bench_eval::run(a),
    }
}

/// Run `f` repeatedly for at least `min_time` seconds; mean seconds per call.
fn time_it(min_time: f64, mut f: impl FnMut()) -> f64 {
    f();
    let t = Instant::now();
    let mut k = 0usize;
    while k == 0 || t.elapsed().as_secs_f64() < min_time {
        f();
        k += 1;
    }
    t.elapsed().as_secs_f64() / k as f64
}

fn bench_nl(a: NlArgs) -> anyhow::Result<ExitCode> {
    println!(
        "| file | n | m | jac nnz | hess nnz | tape instr | elements | read | set-up | f | ∇f | g | J | ∇²L |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for f in &a.files {
        let t = Instant::now();
        let data = dmoc::input::read_bytes(f, dmoc::input::InputKind::Nl)?;
        let model = nl::parse(&data, &f.display().to_string())?;
        let read_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let name = f
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let mut p = nl::NlProblem::new(model, &name, &NlOptions::default())?;
        let jac = p.jacobian_structure();
        let hess = p.hessian_structure();
        let setup_s = t.elapsed().as_secs_f64();
        let (n, m) = (p.num_variables(), p.num_constraints());
        let mut x = vec![0.0; n];
        p.initial_point(&mut x);
        let mut g = vec![0.0; m];
        let mut grad = vec![0.0; n];
        let mut jv = vec![0.0; jac.nnz()];
        let lambda = vec![1.0; m];
        let hnnz = hess.as_ref().map_or(0, |h| h.nnz());
        let mut hv = vec![0.0; hnnz];
        let tf = time_it(a.min_time, || {
            let _ = p.objective(&x);
        });
        let tg = time_it(a.min_time, || {
            let _ = p.gradient(&x, &mut grad);
        });
        let tc = time_it(a.min_time, || {
            let _ = p.constraints(&x, &mut g);
        });
        let tj = time_it(a.min_time, || {
            let _ = p.jacobian_values(&x, &mut jv);
        });
        let th = if hess.is_some() {
            time_it(a.min_time, || {
                let _ = p.hessian_values(&x, 1.0, &lambda, &mut hv);
            })
        } else {
            f64::NAN
        };
        let (instr, elems) = p.tape_size();
        let ms = |s: f64| format!("{:.3} ms", s * 1e3);
        println!(
            "| {name} | {n} | {m} | {} | {hnnz} | {instr} | {elems} | {} | {} | {} | {} | {} | {} | {} |",
            jac.nnz(),
            ms(read_s),
            ms(setup_s),
            ms(tf),
            ms(tg),
            ms(tc),
            ms(tj),
            ms(th)
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn read_fstar(path: &Path) -> HashMap<String, (f64, bool)> {
    let mut out = HashMap::new();
    let Ok(text) = dmoc::input::read_text(path, dmoc::input::InputKind::Table) else {
        return out;
    };
    for line in text.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() >= 4 {
            if let Ok(v) = cols[1].parse::<f64>() {
                out.insert(
                    cols[0].to_string(),
                    (v, cols[cols.len() - 1].trim() == "yes"),
                );
            }
        }
    }
    out
}

fn table(a: TableArgs) -> anyhow::Result<ExitCode> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(&a.dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "nl"))
        .collect();
    files.sort();
    let fstar = read_fstar(&a.dir.join("fstar.csv"));
    // Resolved once: a rebuild during a long run would leave /proc/self/exe "(deleted)".
    let exe = std::env::current_exe()?;
    let mut out = String::new();
    let args: Vec<String> = std::env::args().collect();
    writeln!(out, "Made by `{}`.\n", args.join(" "))?;
    let mut head = "| file | n | m |".to_string();
    let mut rule = "|---|---:|---:|".to_string();
    for s in &a.solvers {
        write!(head, " {s} status | {s} objective | {s} iter | {s} time |")?;
        rule.push_str("---|---:|---:|---:|");
    }
    if !fstar.is_empty() {
        head.push_str(" f* (published) | rel. error (first solver) |");
        rule.push_str("---:|---|");
    }
    writeln!(out, "{head}\n{rule}")?;
    let mut summary: HashMap<String, usize> = HashMap::new();
    // files where the first column is optimal, and per column how many of those it solves
    let mut first_optimal = 0usize;
    let mut optimal_on_first = vec![0usize; a.solvers.len()];
    for f in &files {
        let name = f
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let mut row = String::new();
        let mut first_obj = None;
        let mut first_ok = false;
        match nl::load(f, &NlOptions::default()) {
            Err(e) => {
                write!(row, "| {name} | | |")?;
                for _ in &a.solvers {
                    write!(row, " refused: {} | | | |", e.to_string().replace('|', "/"))?;
                }
            }
            Ok(p) => {
                let (n, m) = (p.num_variables(), p.num_constraints());
                write!(row, "| {name} | {n} | {m} |")?;
                let mut first_is_optimal = false;
                for (k, s) in a.solvers.iter().enumerate() {
                    if s.kind != SolverKind::Ipopt && n > a.max_n_other {
                        row.push_str(" (skipped: n too large) | | | |");
                        continue;
                    }
                    let options: Vec<String> =
                        a.options.iter().chain(&s.options).cloned().collect();
                    match solve_child(&exe, f, s.kind, &options, a.timeout)? {
                        Outcome::Solved(r) => {
                            *summary.entry(format!("{s} {}", r.status)).or_default() += 1;
                            if k == 0 {
                                first_obj = Some(r.objective);
                                first_ok = r.status == "optimal" || r.status == "acceptable";
                                first_is_optimal = r.status == "optimal";
                                first_optimal += usize::from(first_is_optimal);
                            }
                            if first_is_optimal && r.status == "optimal" {
                                optimal_on_first[k] += 1;
                            }
                            let viol = if r.constraint_violation > 1e-6 {
                                format!(" (viol {:.1e})", r.constraint_violation)
                            } else {
                                String::new()
                            };
                            write!(
                                row,
                                " {}{viol} | {:.9e} | {} | {:.3} s |",
                                r.status, r.objective, r.iterations, r.time_s
                            )?;
                        }
                        Outcome::Timeout => {
                            *summary.entry(format!("{s} timeout")).or_default() += 1;
                            write!(row, " timeout ({} s wall) | | | |", a.timeout)?;
                        }
                        Outcome::Failed(e) => {
                            *summary.entry(format!("{s} error")).or_default() += 1;
                            write!(row, " error: {e} | | | |")?;
                        }
                    }
                }
            }
        }
        if !fstar.is_empty() {
            match (fstar.get(&name), first_obj) {
                (Some(&(fs, disputed)), Some(obj)) => {
                    let rel = (obj - fs).abs() / fs.abs().max(1.0);
                    let verdict = if rel <= 2e-5 {
                        "match"
                    } else if disputed {
                        "differs (disputed f*)"
                    } else if first_ok {
                        "differs (other local optimum?)"
                    } else {
                        "differs (not solved)"
                    };
                    write!(
                        row,
                        " {fs:.10e}{} | {rel:.1e} {verdict} |",
                        if disputed { " (disputed)" } else { "" }
                    )?;
                }
                (Some(&(fs, _)), None) => write!(row, " {fs:.10e} | |")?,
                _ => row.push_str(" | |"),
            }
        }
        writeln!(out, "{row}")?;
        eprintln!("{row}");
    }
    let mut keys: Vec<_> = summary.into_iter().collect();
    keys.sort();
    writeln!(
        out,
        "\nSummary: {}",
        keys.iter()
            .map(|(k, v)| format!("{k}: {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    )?;
    if a.solvers.len() > 1 {
        let pct = |k: usize| 100.0 * k as f64 / first_optimal.max(1) as f64;
        writeln!(
            out,
            "\nOn the {first_optimal} files where `{}` is optimal: {}.",
            a.solvers[0],
            a.solvers[1..]
                .iter()
                .zip(&optimal_on_first[1..])
                .map(|(s, &k)| format!("`{s}` optimal on {k} ({:.1} %)", pct(k)))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
    }
    match &a.out {
        Some(p) => std::fs::write(p, out)?,
        None => print!("{out}"),
    }
    Ok(ExitCode::SUCCESS)
}
