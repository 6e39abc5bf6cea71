//! `dmoc bench table` with solver columns that carry their own options
//! (`--solver sqp:hessian=bfgs`), on two vendored HS files (tests/data/nl/cute, provenance
//! in its README).

use std::path::{Path, PathBuf};

mod common;
use common::dmoc;

fn folder_with(files: &[&str]) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dmoc-sqp-bench-table-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nl/cute");
    for f in files {
        std::fs::copy(src.join(f), d.join(f)).unwrap();
    }
    d
}

#[test]
fn a_column_per_solver_variant_and_the_optimal_count() {
    let dir = folder_with(&["hs066.nl", "hs076.nl"]);
    let out = dir.join("table.md");
    let run = dmoc()
        .args(["bench", "table"])
        .arg(&dir)
        .args(["--solver", "ipopt", "--solver", "sqp"])
        .args(["--solver", "sqp:hessian=bfgs,max_iter=500"])
        .args(["--timeout", "60", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let table = std::fs::read_to_string(&out).unwrap();
    assert!(
        table.contains("| sqp status |")
            && table.contains("| sqp hessian=bfgs max_iter=500 status |"),
        "{table}"
    );
    let rows: Vec<&str> = table.lines().filter(|l| l.starts_with("| hs0")).collect();
    assert_eq!(rows.len(), 2, "{table}");
    for r in &rows {
        // file, n, m, then 4 cells per solver: all three optimal
        let cells: Vec<&str> = r.split('|').map(str::trim).collect();
        assert_eq!(
            (cells[4], cells[8], cells[12]),
            ("optimal", "optimal", "optimal"),
            "{r}"
        );
    }
    assert!(
        table.contains(
            "On the 2 files where `ipopt` is optimal: `sqp` optimal on 2 (100.0 %), \
             `sqp hessian=bfgs max_iter=500` optimal on 2 (100.0 %)."
        ),
        "{table}"
    );
    // a column option the solver does not know is refused before any solve
    let bad = dmoc()
        .args(["bench", "table"])
        .arg(&dir)
        .args(["--solver", "sqp:no_such_option=1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("no_such_option"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
