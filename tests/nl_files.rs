//! Every `.nl` file under `../shared/nl/` parses (or is refused naming the feature), and the
//! tape derivatives agree with central differences on every CUTE file.

use std::path::{Path, PathBuf};

use dmoc::nl::{self, NlOptions};
use dmoc::nlp::{check_derivatives, CheckOptions, Nlp};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/nl")
}

fn nl_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e} (the shared .nl data must be beside the project)", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            nl_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "nl") {
            out.push(p);
        }
    }
}

#[test]
fn every_shared_file_parses_or_is_refused_by_name() {
    let mut files = Vec::new();
    nl_files(&data_dir(), &mut files);
    assert!(files.len() >= 146 + 14, "only {} .nl files found", files.len());
    let mut refused = Vec::new();
    for f in &files {
        match nl::load(f, &NlOptions::default()) {
            Ok(p) => {
                assert_eq!(p.num_variables(), p.model.header.n);
                println!("ok      {}", f.display());
            }
            Err(e) => {
                let msg = e.to_string();
                println!("refused {}: {msg}", f.display());
                refused.push((f.clone(), msg));
            }
        }
    }
    for (f, msg) in &refused {
        assert!(
            msg.contains("not supported"),
            "{}: error does not name an unsupported feature: {msg}",
            f.display()
        );
    }
    assert!(refused.len() <= 2, "unexpected refusals: {refused:?}");
}

#[test]
fn cute_derivatives_match_central_differences() {
    let mut files = Vec::new();
    nl_files(&data_dir().join("cute"), &mut files);
    assert_eq!(files.len(), 146);
    let mut failures = Vec::new();
    for f in &files {
        let mut p = nl::load(f, &NlOptions::default()).unwrap();
        let opts = CheckOptions::default();
        let r = check_derivatives(&mut p, None, &opts).unwrap();
        println!("{:<12} n={:<6} m={:<6} worst {:.1e}", p.name, p.num_variables(), p.num_constraints(), r.worst_error());
        if !r.passed() {
            failures.push(format!("{}: {r}", p.name));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
