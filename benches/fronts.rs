//! Comparison of the front methods on the robot arm (not a test):
//! `cargo bench --bench fronts [-- quick]`.
//!
//! Runs every method of `dmoc pareto --method` on the same problem one after the other — the
//! robot arm (the paper's 1156 samples, 36 points; `quick`: 6 × 6 samples, 12 points), then
//! the cart-pole (`problems/cart_pole.toml`, 11 samples, 15 points) — with the default caps of
//! every inner solve, and writes `bench/results/front_methods.md` (indicators, evaluations,
//! failed or dropped attempts, wall time, coverage matrix) and
//! `bench/results/front_methods.svg` (the arm's fronts overlaid).

use std::fmt::Write;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;
use common::front_of;
use dmoc::moo::indicators::{coverage, hypervolume, non_dominated, spacing, spread};
use dmoc::moo::state::normalized_points;
use dmoc::moo::{FrontMethod, FrontState};
use dmoc::problem_file::ProblemFile;
use dmoc::report::compare_figure::{fronts_svg, Series};
use dmoc::solver::{SolverKind, SolverSettings};

/// Largest distance between consecutive points (sorted by J1), normalized units.
fn largest_gap(pts: &[[f64; 2]]) -> f64 {
    let mut s = pts.to_vec();
    s.sort_by(|a, b| a[0].total_cmp(&b[0]));
    s.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .fold(0.0, f64::max)
}

type Run = (FrontMethod, FrontState, f64, Vec<[f64; 2]>);

/// Every method on `pf`: a Markdown section and the runs.
fn compare(pf: &ProblemFile, title: &str, md: &mut String) -> Vec<Run> {
    let points = pf.pareto.as_ref().unwrap().points;
    let ms = pf.methods.clone().unwrap_or_default();
    let settings = SolverSettings::default();
    let mut runs: Vec<Run> = Vec::new();
    for &m in FrontMethod::ALL {
        let t0 = Instant::now();
        let s =
            front_of(pf, m, SolverKind::Ipopt, &settings).unwrap_or_else(|e| panic!("{m}: {e}"));
        let wall = t0.elapsed().as_secs_f64();
        let pts = normalized_points(&s);
        eprintln!("{title} {m}: {} points in {wall:.2} s", pts.len());
        runs.push((m, s, wall, pts));
    }
    // Common hypervolume reference point: 1.1 × the largest coordinates over all fronts and
    // the deterministic point (1, 1).
    let mut r = [1.0f64, 1.0];
    for (_, _, _, pts) in &runs {
        for p in pts {
            r[0] = r[0].max(p[0]);
            r[1] = r[1].max(p[1]);
        }
    }
    let r = [1.1 * r[0], 1.1 * r[1]];
    // Region hypervolume: the scalarizations' region, reference (e_hi, s₂ at the e_lo anchor).
    let eps_anchor = runs
        .iter()
        .find(|(m, ..)| *m == FrontMethod::EpsilonConstraint)
        .and_then(|(_, s, ..)| s.quality.as_ref().and_then(|q| q.anchors));
    let r_region = eps_anchor.map(|a| [ms.region[1], a[0][1]]);
    let samples = runs[0].1.samples;
    let ps = pf.pareto.as_ref().unwrap();
    let _ = writeln!(*md, "## {title}\n");
    let _ = writeln!(
        *md,
        "{} samples, {} points requested, Ipopt with the Gauss–Newton Hessian (scalarizations: \
         quasi-Newton when a Gauss–Newton solve fails), tolerance {:e}, caps per inner solve \
         {} iterations and {} s, region {:?}. Objectives normalized by the deterministic DMOC \
         point (`s = F / F(u_det)`).\n",
        samples, points, ps.tol, ps.max_iter, ps.max_time_s, ms.region
    );
    let _ = writeln!(
        *md,
        "Hypervolume HV: exact 2-D, common reference point ({:.4}, {:.4}) (1.1 × the largest \
         coordinates over all fronts). HV region: reference point {} (the scalarizations' \
         region J1 ≤ {} J1_det and the miss of its low-effort anchor). Spacing (Schott) and \
         spread Δ (Deb, no extreme points) in normalized units; largest gap: longest step \
         between neighbouring points. Sample passes V/G/GN: passes over all samples computing \
         values / + gradients / + Gauss–Newton Hessians (one pass = one objective evaluation).\n",
        r[0],
        r[1],
        r_region.map_or("—".into(), |r| format!("({:.4}, {:.4})", r[0], r[1])),
        ms.region[1]
    );
    let _ = writeln!(
        *md,
        "| method | points | failed or dropped | J1 range (normalized) | HV | HV region | spacing | spread Δ | largest gap | evaluations | passes V/G/GN | wall time (s) |"
    );
    let _ = writeln!(*md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (m, s, wall, pts) in &runs {
        let q = s.quality.as_ref().unwrap();
        let lo = pts.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(non_dominated(pts).len(), pts.len());
        let _ = writeln!(
            *md,
            "| {m} | {} | {} | {lo:.3} – {hi:.3} | {:.5} | {} | {:.4} | {:.3} | {:.4} | {} | {:?} | {wall:.2} |",
            pts.len(),
            s.failed.len(),
            hypervolume(pts, r),
            r_region.map_or("—".into(), |rr| format!("{:.5}", hypervolume(pts, rr))),
            spacing(pts),
            spread(pts, None),
            largest_gap(pts),
            q.evaluations,
            q.sample_passes
        );
    }
    let _ = writeln!(
        *md,
        "\nCoverage C(row, column): fraction of the column's points weakly dominated by a point \
         of the row's front.\n"
    );
    let _ = write!(*md, "| C(row, col) |");
    for (m, ..) in &runs {
        let _ = write!(*md, " {m} |");
    }
    let _ = writeln!(*md);
    let _ = writeln!(*md, "|---|{}", "---|".repeat(runs.len()));
    for (ma, _, _, a) in &runs {
        let _ = write!(*md, "| {ma} |");
        for (_, _, _, b) in &runs {
            let _ = write!(*md, " {:.2} |", coverage(a, b));
        }
        let _ = writeln!(*md);
    }
    let _ = writeln!(*md);
    for (m, s, ..) in &runs {
        for f in &s.failed {
            let _ = writeln!(*md, "- {m}: {}", f.note.as_deref().unwrap_or("(no note)"));
        }
    }
    let _ = writeln!(*md);
    runs
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let mut pf = ProblemFile::builtin().unwrap();
    if quick {
        for p in &mut pf.uncertainty.as_mut().unwrap().parameters {
            p.nodes = 6;
        }
    }
    pf.pareto.as_mut().unwrap().points = if quick { 12 } else { 36 };
    let commit = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let mut md = String::new();
    let _ = writeln!(md, "# Front methods on the robot arm and the cart-pole\n");
    let _ = writeln!(
        md,
        "Command: `cargo bench --bench fronts{}` (writes this file and `front_methods.svg`), \
         code of commit `{commit}`; machine: {} cores shared with other jobs (wall times are \
         indicative). Every method runs with the default caps of each inner solve \
         (`[pareto] max_iter`, `max_time_s`); failed or dropped attempts are listed under each \
         table with their reason. Interpretation: `docs/fronts.md`.\n",
        if quick { " -- quick" } else { "" },
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let runs = compare(&pf, "Robot arm (problems/two_link.toml)", &mut md);
    let cart = ProblemFile::parse(
        include_str!("../problems/cart_pole.toml"),
        "problems/cart_pole.toml",
    )
    .unwrap();
    compare(&cart, "Cart-pole (problems/cart_pole.toml)", &mut md);
    let samples = runs[0].1.samples;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/results");
    std::fs::create_dir_all(&dir).unwrap();
    let name = if quick {
        "front_methods_quick"
    } else {
        "front_methods"
    };
    std::fs::write(dir.join(format!("{name}.md")), &md).unwrap();
    let series: Vec<Series> = runs
        .iter()
        .map(|(m, _, _, pts)| Series {
            label: m.as_str(),
            points: pts,
        })
        .collect();
    let svg = fronts_svg(
        &format!("Robot arm: fronts by method ({samples} samples)"),
        &series,
        [1.0, 1.0],
    );
    std::fs::write(dir.join(format!("{name}.svg")), svg).unwrap();
    print!("{md}");
}
