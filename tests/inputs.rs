//! Bounded inputs: every file dmoc reads is refused by its type (devices, FIFOs, directories)
//! or its size (over the cap of its kind, `DMOC_MAX_INPUT_MB` to change it) before it is read,
//! and expressions parse in time linear in their length, with bounded nesting, no recursion
//! over the expression graph and errors that quote a short window around the column.
//!
//! Every run of the binary is killed after a deadline, so a regression (reading `/dev/zero`
//! until memory runs out, blocking on a FIFO, quadratic parsing) fails instead of hanging.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use dmoc::mechanics::symbolic::{Entry, SymbolicSpec, SymbolicSystem};
use dmoc::symbolic::graph::Fun;
use dmoc::symbolic::parse::{parse_with_limits, Limits, MAX_DEPTH, MAX_EXPRESSION_BYTES};
use dmoc::symbolic::{parse, Graph, Id, Tape};

mod common;

/// Refusals and short errors must come at once; this only separates "at once" from "reads
/// until killed / quadratic".
const DEADLINE: Duration = Duration::from_secs(20);

/// Longest stderr an error may print.
const SHORT: usize = 2048;

struct Run {
    code: Option<i32>,
    stderr: String,
    secs: f64,
}

/// Run the binary with `args` (and `env`), killed after `limit`.
fn dmoc(args: &[&str], env: &[(&str, &str)], limit: Duration) -> Run {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dmoc"));
    cmd.args(args)
        .env_remove("DMOC_MAX_INPUT_MB")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let t = Instant::now();
    let mut child = cmd.spawn().expect("start dmoc");
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = pipe.read_to_end(&mut s);
        s
    });
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "dmoc {} did not finish within {} s (killed)",
                args.join(" "),
                limit.as_secs()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let secs = t.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&reader.join().unwrap()).into_owned();
    println!(
        "dmoc {}: {secs:.2} s, exit {:?}, {} bytes on stderr",
        args.iter()
            .map(|a| if a.len() > 60 { "…" } else { a })
            .collect::<Vec<_>>()
            .join(" "),
        status.code(),
        stderr.len()
    );
    Run {
        code: status.code(),
        stderr,
        secs,
    }
}

fn tmp(name: &str) -> PathBuf {
    common::tmp_dir("inputs", name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A refusal: a failure exit (not a signal), a short message containing every `needle`.
fn refused(r: &Run, needles: &[&str]) {
    assert!(
        matches!(r.code, Some(1 | 2)),
        "exit {:?}: {}",
        r.code,
        r.stderr
    );
    assert!(
        r.stderr.len() < SHORT,
        "{} bytes: {}",
        r.stderr.len(),
        r.stderr
    );
    for n in needles {
        assert!(r.stderr.contains(n), "`{n}` not in: {}", r.stderr);
    }
}

/// A pendulum problem file with the given potential (and mass-matrix entry).
fn pendulum(potential: &str, mass: &str, intervals: usize) -> String {
    format!(
        r#"name = "long"
[system]
kind = "lagrangian"
coordinates = ["th"]
parameters = {{ m = 1.0, L = 1.0, g = 9.81 }}
mass_matrix = [["{mass}"]]
potential = "{potential}"
input_matrix = [[1]]
[ocp]
t_final = 2.0
intervals = {intervals}
q0 = [0.0]
q_final = [3.141592653589793]
"#
    )
}

fn urdf_problem(file: &str) -> String {
    format!(
        r#"name = "u"
[system]
kind = "urdf"
file = "{file}"
frame = "tool0"
[ocp]
t_final = 1.0
intervals = 10
q0 = [0.0, -1.2, 1.2]
target = [0.4, 0.5, 0.4]
"#
    )
}

#[test]
fn special_files_are_refused_at_once() {
    let dir = tmp("special");
    let urdf_zero = dir.join("urdf_zero.toml");
    std::fs::write(&urdf_zero, urdf_problem("/dev/zero")).unwrap();
    let urdf_random = dir.join("urdf_random.toml");
    std::fs::write(&urdf_random, urdf_problem("/dev/urandom")).unwrap();
    // `--resume DIR` and the AMPL protocol find their files by name: links to /dev/zero
    let resume = dir.join("resume");
    std::fs::create_dir_all(&resume).unwrap();
    std::os::unix::fs::symlink("/dev/zero", resume.join("front.json")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.join("stub.nl")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.nl")).unwrap();
    let stub = dir.join("stub");
    let zero_nl = dir.join("zero.nl");
    let dev = "a character device, not a regular file";
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (vec!["ocp", "/dev/zero"], "a problem file", "/dev/zero"),
        (
            vec!["ocp", "/dev/urandom"],
            "a problem file",
            "/dev/urandom",
        ),
        (vec!["pareto", "/dev/zero"], "a problem file", "/dev/zero"),
        (vec!["model", "/dev/zero"], "a URDF file", "/dev/zero"),
        (vec!["model", "/dev/urandom"], "a URDF file", "/dev/urandom"),
        (vec!["ocp", s(&urdf_zero)], "a URDF file", "/dev/zero"),
        (vec!["ocp", s(&urdf_random)], "a URDF file", "/dev/urandom"),
        (vec!["solve", "/dev/zero"], "a .nl file", "/dev/zero"),
        (vec!["check", s(&zero_nl)], "a .nl file", "zero.nl"),
        (vec![s(&stub), "-AMPL"], "a .nl file", "stub.nl"),
        (
            vec!["check-samples", "--controls", "/dev/zero"],
            "a front.json",
            "/dev/zero",
        ),
        (
            vec!["pareto", "--resume", s(&resume)],
            "a front.json",
            "front.json",
        ),
    ];
    for (args, kind, name) in &cases {
        let r = dmoc(args, &[], DEADLINE);
        refused(&r, &[name, dev, kind]);
    }
    let r = dmoc(&["ocp", s(&dir)], &[], DEADLINE);
    refused(&r, &["a directory, not a regular file"]);
    // a FIFO is refused by its type without being opened (opening it would block)
    let fifo = dir.join("fifo");
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let r = dmoc(&["ocp", s(&fifo)], &[], DEADLINE);
        refused(&r, &["a FIFO (named pipe), not a regular file"]);
        let p = dir.join("urdf_fifo.toml");
        std::fs::write(&p, urdf_problem(s(&fifo))).unwrap();
        let r = dmoc(&["ocp", s(&p)], &[], DEADLINE);
        refused(&r, &["FIFO", "a URDF file"]);
    } else {
        println!("no mkfifo here: the FIFO case is not run");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sparse file of `len` bytes (no disk used): the cap is checked on the length before a
/// byte is read.
fn sparse(path: &Path, len: u64) {
    std::fs::File::create(path).unwrap().set_len(len).unwrap();
}

#[test]
fn files_over_their_cap_are_refused_naming_the_cap() {
    let dir = tmp("caps");
    const MIB: u64 = 1 << 20;
    let problem = dir.join("big.toml");
    sparse(&problem, 16 * MIB + 1);
    let urdf = dir.join("big.urdf");
    sparse(&urdf, 64 * MIB + 1);
    let nl = dir.join("big.nl");
    sparse(&nl, 1024 * MIB + 1);
    let front = dir.join("front.json");
    sparse(&front, 1024 * MIB + 1);
    let how = "set DMOC_MAX_INPUT_MB=N to allow N MiB";
    for (args, needles) in [
        (
            vec!["ocp", s(&problem)],
            ["16777217 bytes", "cap of 16 MiB", "for a problem file"],
        ),
        (
            vec!["model", s(&urdf)],
            ["67108865 bytes", "cap of 64 MiB", "for a URDF file"],
        ),
        (
            vec!["solve", s(&nl)],
            ["1073741825 bytes", "cap of 1024 MiB", "for a .nl file"],
        ),
        (
            vec!["check-samples", "--controls", s(&front)],
            ["1073741825 bytes", "cap of 1024 MiB", "for a front.json"],
        ),
    ] {
        let r = dmoc(&args, &[], DEADLINE);
        refused(&r, &needles);
        refused(&r, &[how, args.last().unwrap()]);
    }
    // the variable moves every cap, both ways
    let r = dmoc(
        &["ocp", s(&problem)],
        &[("DMOC_MAX_INPUT_MB", "32")],
        DEADLINE,
    );
    refused(&r, &["TOML parse error"]);
    assert!(!r.stderr.contains("cap of"), "{}", r.stderr);
    let small = dir.join("small.nl");
    sparse(&small, 2 * MIB);
    let r = dmoc(
        &["solve", s(&small)],
        &[("DMOC_MAX_INPUT_MB", "1")],
        DEADLINE,
    );
    refused(&r, &["2 MiB (2097152 bytes)", "cap of 1 MiB"]);
    for bad in ["abc", "0", "-3", "1.5"] {
        let r = dmoc(
            &["ocp", s(&problem)],
            &[("DMOC_MAX_INPUT_MB", bad)],
            DEADLINE,
        );
        refused(
            &r,
            &[
                &format!("DMOC_MAX_INPUT_MB=`{bad}`"),
                "not a whole number of MiB",
            ],
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `n` bytes (about) of `-m*g*L/2*cos(th) + 1e-9*cos(th + k e-5) + …`, and its value at `th`
/// summed in the parser's order.
fn long_sum(n: usize, th: f64) -> (String, f64) {
    let mut src = String::from("-m*g*L/2*cos(th)");
    let mut value = -9.81 / 2.0 * th.cos();
    let mut k = 0usize;
    while src.len() < n {
        let c = (k % 100_000) as f64 * 1e-5;
        src.push_str(&format!(" + 1e-9*cos(th + {}e-5)", k % 100_000));
        value += 1e-9 * (th + c).cos();
        k += 1;
    }
    (src, value)
}

/// `f` on another thread, failed if it has not finished after `limit`.
fn within<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|e| panic!("not finished within {} s: {e}", limit.as_secs()))
}

#[test]
fn expressions_parse_in_linear_time() {
    // before: 0.2 s for 100 KB, 24 s for 1 MB (columns counted from the start for every
    // byte); a 4 MiB expression would have taken about 10 minutes
    let (timings, errors) = within(Duration::from_secs(60), || {
        let mut timings = Vec::new();
        for (n, limits) in [
            (MAX_EXPRESSION_BYTES - 100, Limits::default()),
            (
                4 * MAX_EXPRESSION_BYTES,
                Limits {
                    max_bytes: 8 * MAX_EXPRESSION_BYTES,
                    ..Limits::default()
                },
            ),
        ] {
            let th = 0.7;
            let (src, value) = long_sum(n, th);
            let mut g = Graph::new();
            let ins: Vec<Id> = (0..4).map(|i| g.input(i)).collect();
            let resolve = |name: &str| match name {
                "th" => Some(ins[0]),
                "m" => Some(ins[1]),
                "g" => Some(ins[2]),
                "L" => Some(ins[3]),
                _ => None,
            };
            let t = Instant::now();
            let id = parse_with_limits(&src, &mut g, &resolve, &limits).unwrap();
            let secs = t.elapsed().as_secs_f64();
            let at = [th, 1.0, 9.81, 1.0];
            let direct = g.eval(id, &at);
            let tape = Tape::compile(&g, &[id], 4);
            let mut out = [0.0];
            tape.eval::<f64>(&[&at[..]], &[], &mut out);
            assert!((direct - value).abs() <= 1e-12, "{direct} vs {value}");
            assert!((out[0] - value).abs() <= 1e-12, "{} vs {value}", out[0]);
            timings.push((src.len(), secs, g.len()));
        }
        // over the default cap: refused at once, with a short message
        let (src, _) = long_sum(MAX_EXPRESSION_BYTES + 1, 0.0);
        let mut g = Graph::new();
        let th = g.input(0);
        let e = parse(&src, &mut g, &|n: &str| (n == "th").then_some(th)).unwrap_err();
        (timings, e.to_string())
    });
    for (bytes, secs, nodes) in &timings {
        println!(
            "parse of {bytes} bytes: {secs:.3} s ({:.3} s per MiB), {nodes} nodes",
            secs * (1 << 20) as f64 / *bytes as f64
        );
    }
    // the graph holds a bounded number of nodes per input byte (one per operator at most)
    for (bytes, _, nodes) in &timings {
        assert!(*nodes <= bytes / 2, "{nodes} nodes for {bytes} bytes");
    }
    assert!(
        errors.contains("over the limit of 1048576 bytes") && errors.len() < 200,
        "{errors}"
    );
    // problem files take the same default cap (raised by DMOC_MAX_INPUT_MB)
    assert_eq!(
        dmoc::input::InputKind::Expression.default_cap(),
        MAX_EXPRESSION_BYTES as u64
    );
}

/// The fastest of `reps` parses of `src` (seconds) and the node count of the graph.
fn best_parse(src: &str, reps: usize) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut nodes = 0;
    for _ in 0..reps {
        let mut g = Graph::new();
        let ins: Vec<Id> = (0..4).map(|i| g.input(i)).collect();
        let resolve = |name: &str| match name {
            "th" => Some(ins[0]),
            "m" => Some(ins[1]),
            "g" => Some(ins[2]),
            "L" => Some(ins[3]),
            _ => None,
        };
        let t = Instant::now();
        parse(src, &mut g, &resolve).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        nodes = g.len();
    }
    (best, nodes)
}

#[test]
fn twenty_times_the_text_is_about_twenty_times_the_parse() {
    // 50 KB and 1 MB (20 times as long), the fastest of 3 parses each: linear parsing takes
    // about 20 times as long, the quadratic parser of before took about 400 times (0.62 s
    // for 100 KB, 36 s for 1 MB). The bound 80 (plus 20 ms) leaves room for caches and a
    // busy machine; the times are printed.
    let (small, _) = long_sum(50_000, 0.0);
    let (large, _) = long_sum(MAX_EXPRESSION_BYTES - 100, 0.0);
    let ((t_small, n_small), (t_large, n_large)) = within(Duration::from_secs(60), move || {
        (best_parse(&small, 3), best_parse(&large, 3))
    });
    println!(
        "parse of 50 KB: {:.4} s ({n_small} nodes), of 1 MiB: {:.4} s ({n_large} nodes), ratio {:.1}",
        t_small,
        t_large,
        t_large / t_small
    );
    assert!(
        t_large <= 80.0 * t_small + 0.02,
        "1 MiB took {t_large} s, 50 KB {t_small} s: not linear"
    );
    // a generous bound on the capability "1 MB in under 1 s" (about 0.1 s here)
    assert!(t_large < 10.0, "1 MiB took {t_large} s");
}

#[test]
fn long_expressions_through_the_command_line() {
    let dir = tmp("long");
    // five expressions of ~1 MiB (four mass-matrix entries and a potential with a syntax
    // error at its end): before, 24 s each
    let (sum, _) = long_sum(MAX_EXPRESSION_BYTES - 100, 0.0);
    let entry = sum.replace("th", "a");
    let text = format!(
        r#"name = "long"
[system]
kind = "lagrangian"
coordinates = ["a", "b"]
parameters = {{ m = 1.0, L = 1.0, g = 9.81 }}
mass_matrix = [["{entry}", "{entry}"], ["{entry}", "{entry}"]]
potential = "{entry} +"
input_matrix = [[1], [0]]
[ocp]
t_final = 2.0
intervals = 4
q0 = [0.0, 0.0]
q_final = [1.0, 0.0]
"#
    );
    let p = dir.join("syntax.toml");
    std::fs::write(&p, text).unwrap();
    let r = dmoc(&["ocp", s(&p)], &[], DEADLINE);
    refused(
        &r,
        &[
            "system.potential (an expression of",
            &format!("column {}", entry.len() + 3),
            "found the end of the expression, near `…",
        ],
    );
    // the whole message for five 1 MiB expressions is under 1 KB (the expression is not echoed)
    assert!(
        r.stderr.len() < 1024,
        "{} bytes: {}",
        r.stderr.len(),
        r.stderr
    );
    // one valid ~1 MiB potential: parsed, differentiated, compiled and solved (4 intervals);
    // 26 s before, about 3 s here
    let (sum, _) = long_sum(MAX_EXPRESSION_BYTES - 100, 0.0);
    let p = dir.join("valid.toml");
    std::fs::write(&p, pendulum(&sum, "m*L^2/3", 4)).unwrap();
    let r = dmoc(&["ocp", s(&p)], &[], Duration::from_secs(120));
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    println!(
        "dmoc ocp with a potential of {} bytes: {:.2} s",
        sum.len(),
        r.secs
    );
    // over the cap of one expression
    let (sum, _) = long_sum(MAX_EXPRESSION_BYTES + 1, 0.0);
    let p = dir.join("over.toml");
    std::fs::write(&p, pendulum(&sum, "m*L^2/3", 4)).unwrap();
    let r = dmoc(&["ocp", s(&p)], &[], DEADLINE);
    refused(
        &r,
        &[
            "system.potential",
            "over the limit of 1048576 bytes",
            "set DMOC_MAX_INPUT_MB=N to allow N MiB",
        ],
    );
    // ... and accepted with the cap raised
    let r = dmoc(
        &["ocp", s(&p)],
        &[("DMOC_MAX_INPUT_MB", "2")],
        Duration::from_secs(120),
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    // a TOML error on a 1 MiB line quotes a window of it, not the line
    let p = dir.join("toml.toml");
    std::fs::write(
        &p,
        pendulum(&sum, "m*L^2/3", 4).replace(&format!("\"{sum}\""), &format!("\"{sum}")),
    )
    .unwrap();
    let r = dmoc(&["ocp", s(&p)], &[], DEADLINE);
    refused(&r, &["TOML parse error at line", "near `"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Expressions of `x` nested 10^5 deep.
fn deep(x: &str) -> Vec<String> {
    let d = 100_000;
    vec![
        "sin(".repeat(d) + x + &")".repeat(d),
        "(".repeat(d) + x + &")".repeat(d),
        "-".repeat(d) + x,
        "+".repeat(d) + x,
        format!("{x}^").repeat(d) + x,
        format!("{x}**").repeat(d) + x,
        "exp(-(".repeat(d) + x + &"))".repeat(d),
    ]
}

#[test]
fn deep_nesting_is_a_short_error() {
    let mut g = Graph::new();
    let x = g.input(0);
    let resolve = move |n: &str| (n == "x").then_some(x);
    for src in &deep("x") {
        let t = Instant::now();
        let e = parse(src, &mut g, &resolve).unwrap_err();
        let text = e.to_string();
        println!("{:.4} s: {text}", t.elapsed().as_secs_f64());
        assert!(text.contains("nested too deeply"), "{text}");
        assert!(text.len() < 300, "{text}");
        assert!(e.column < 2000, "{text}");
    }
    // at the cap it parses, and its derivative is the chain rule's (against differences)
    let src = "sin(".repeat(MAX_DEPTH) + "x" + &")".repeat(MAX_DEPTH);
    let id = parse(&src, &mut g, &resolve).unwrap();
    let dx = g.diff(id, 0);
    let (x0, h) = (0.3, 1e-6);
    let fd = (g.eval(id, &[x0 + h]) - g.eval(id, &[x0 - h])) / (2.0 * h);
    assert!((g.eval(dx, &[x0]) - fd).abs() < 1e-8);
    // through the command line
    let dir = tmp("deep");
    for (k, src) in deep("th").iter().enumerate() {
        let p = dir.join(format!("deep{k}.toml"));
        std::fs::write(&p, pendulum(src, "m*L^2/3", 4)).unwrap();
        let r = dmoc(&["ocp", s(&p)], &[], DEADLINE);
        refused(
            &r,
            &["system.potential (an expression of", "nested too deeply"],
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Central difference of `f` at `x`.
fn central(g: &Graph, f: Id, x: f64, h: f64) -> f64 {
    (g.eval(f, &[x + h]) - g.eval(f, &[x - h])) / (2.0 * h)
}

#[test]
fn long_chains_need_no_stack() {
    // graphs far deeper than the parser's nesting cap: long sums and products from the text,
    // 10^5 nested sines from the graph API; derivatives, tapes and direct evaluation are all
    // iterative (a recursive pass would overflow this thread's 2 MiB stack)
    let n = 400_000;
    let mut g = Graph::new();
    let x = g.input(0);
    let resolve = move |s: &str| (s == "x").then_some(x);
    let sum = parse(&vec!["x"; n].join("+"), &mut g, &resolve).unwrap();
    let product = parse(&vec!["x"; n].join("*"), &mut g, &resolve).unwrap();
    let mut sines = x;
    for _ in 0..100_000 {
        sines = g.unary(Fun::Sin, sines);
    }
    let x0 = 1.0 + 1e-7;
    // (f, step, relative tolerance of the differences); the product's differences are
    // limited by n³h² and by the rounding of 4·10^5 products
    for (name, f, h, tol) in [
        ("sum", sum, 0.1, 1e-6),
        ("product", product, 1e-8, 1e-4),
        ("sines", sines, 1e-4, 1e-5),
    ] {
        let d = g.diff(f, 0);
        let dd = g.diff(d, 0);
        let tape = Tape::compile(&g, &[f, d, dd], 1);
        let mut out = [0.0; 3];
        tape.eval::<f64>(&[&[x0][..]], &[], &mut out);
        let direct = [g.eval(f, &[x0]), g.eval(d, &[x0]), g.eval(dd, &[x0])];
        for k in 0..3 {
            assert!(
                (out[k] - direct[k]).abs() <= 1e-13 * direct[k].abs(),
                "{name} {k}: {} vs {}",
                out[k],
                direct[k]
            );
        }
        let fd = central(&g, f, x0, h);
        let fd2 = central(&g, d, x0, h);
        println!(
            "{name}: f' = {:e} (differences {fd:e}), f'' = {:e} ({fd2:e})",
            out[1], out[2]
        );
        assert!(
            (out[1] - fd).abs() <= tol * fd.abs() + 1e-12,
            "{name}: {} vs {fd}",
            out[1]
        );
        assert!(
            (out[2] - fd2).abs() <= tol * fd2.abs() + 1e-9,
            "{name}: {} vs {fd2}",
            out[2]
        );
    }
    assert_eq!(g.eval(sum, &[2.0]), 2.0 * n as f64);
    let d = g.diff(product, 0);
    let exact = n as f64 * x0.powi(n as i32 - 1);
    assert!((g.eval(d, &[x0]) - exact).abs() < 1e-9 * exact);
}

#[test]
fn a_long_mass_matrix_entry_is_checked_for_symmetry() {
    // M01 and M10 are different nodes of the same value, so the symmetry check evaluates both
    // directly (recursively before: a stack overflow for 300 000 terms)
    let chain = vec!["a"; 300_000].join("+");
    let s = |x: &str| x.to_string();
    let spec = SymbolicSpec {
        coordinates: vec![s("a"), s("b")],
        parameters: vec![(s("k"), 1e-6)],
        mass_matrix: vec![
            vec![s("1"), format!("k*({chain})")],
            vec![format!("({chain})/(1/k)"), s("1")],
        ],
        potential: s("0"),
        input_matrix: vec![vec![Entry::Number(1.0)], vec![Entry::Number(0.0)]],
    };
    let sys = within(Duration::from_secs(60), move || SymbolicSystem::new(&spec));
    assert_eq!(sys.unwrap().dof(), 2);
}
