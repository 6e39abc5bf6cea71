//! Malformed `.nl` input gives an error naming a line or byte offset, never a panic.
//! Seeds are vendored files (`tests/data/nl/`).

mod common;

use std::cell::Cell;

use dmoc::nl::{self, NlOptions, NlProblem};
use dmoc::nlp::Nlp;
use dmoc::Error;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn data(rel: &str) -> Vec<u8> {
    let p = common::vendored_file(rel);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Seeds: text files with many segment kinds, defined variables, suffixes, and binary files.
const SEEDS: &[&str] = &[
    "samples/hs071.pyomo610.nl",
    "samples/asl/ch3.nl",
    "samples/nlwriter2/ex_text.nl",
    "samples/nlwriter2/ex_binary.nl",
    "samples/amplnlreader/hs13.nl",
    "samples/amplnlreader/brownden.nl",
    "samples/amplnlreader/hs009.nl",
    "cute/hs108.nl",
    "cute/bt11.nl",
    "cute/polak1.nl",
];

/// Parse, and if that works set the problem up and evaluate everything at the start point.
/// Returns the parse error message, if any.
fn exercise(bytes: &[u8]) -> Option<String> {
    match nl::parse(bytes, "mutated.nl") {
        Err(Error::Parse { message, .. }) => Some(message),
        Err(e) => panic!("parse returned a non-parse error: {e}"),
        Ok(model) => {
            if let Ok(mut p) = NlProblem::new(model, "mutated", &NlOptions::default()) {
                let (n, m) = (p.num_variables(), p.num_constraints());
                let mut x = vec![0.0; n];
                p.initial_point(&mut x);
                let _ = p.objective(&x);
                let _ = p.gradient(&x, &mut vec![0.0; n]);
                let _ = p.constraints(&x, &mut vec![0.0; m]);
                let nj = p.jacobian_structure().nnz();
                let _ = p.jacobian_values(&x, &mut vec![0.0; nj]);
                if let Some(h) = p.hessian_structure() {
                    let _ = p.hessian_values(&x, 1.0, &vec![1.0; m], &mut vec![0.0; h.nnz()]);
                }
            }
            None
        }
    }
}

fn assert_located(msg: &str) {
    assert!(
        msg.starts_with("line ") || msg.starts_with("byte offset "),
        "error without a line or byte offset: {msg}"
    );
}

#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Flip(usize, u8),
    DeleteLine(usize),
    DuplicateLine(usize),
    ReplaceToken(usize, &'static str),
    Garbage(usize, Vec<u8>),
}

fn apply(bytes: &[u8], m: &Mutation) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let lines = |b: &[u8]| -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        let mut s = 0;
        for (i, &c) in b.iter().enumerate() {
            if c == b'\n' {
                v.push((s, i + 1));
                s = i + 1;
            }
        }
        if s < b.len() {
            v.push((s, b.len()));
        }
        v
    };
    match m {
        Mutation::Truncate(k) => b.truncate(k % (bytes.len() + 1)),
        Mutation::Flip(k, x) => {
            let i = k % b.len();
            b[i] ^= x | 1;
        }
        Mutation::DeleteLine(k) => {
            let l = lines(&b);
            let (s, e) = l[k % l.len()];
            b.drain(s..e);
        }
        Mutation::DuplicateLine(k) => {
            let l = lines(&b);
            let (s, e) = l[k % l.len()];
            let copy = b[s..e].to_vec();
            b.splice(s..s, copy);
        }
        Mutation::ReplaceToken(k, t) => {
            let l = lines(&b);
            let (s, e) = l[k % l.len()];
            let e = if b[e - 1] == b'\n' { e - 1 } else { e };
            let s = if e > s + 1 { s + 1 } else { s };
            b.splice(s..e, t.bytes());
        }
        Mutation::Garbage(k, g) => {
            let i = k % (b.len() + 1);
            b.splice(i..i, g.iter().copied());
        }
    }
    b
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), any::<u8>()).prop_map(|(k, x)| Mutation::Flip(k, x)),
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (
            any::<usize>(),
            prop::sample::select(vec![
                "1.2.3",
                "-",
                "1e999999",
                "nan",
                "99999999999999999999",
                "-7",
                "o7",
                "x",
                "",
                "2147483647",
                "é",
            ])
        )
            .prop_map(|(k, t)| Mutation::ReplaceToken(k, t)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(k, g)| Mutation::Garbage(k, g)),
    ]
}

/// Mutated files per run.
const CASES: u32 = 3000;

/// One run of the property "a mutated file is parsed or rejected with a located error, and
/// evaluating a parsed one never panics", on exactly [`CASES`] mutated files (counted by
/// this test alone), from a fixed random seed so that a failure reproduces.
#[test]
fn mutated_files_never_panic() {
    let seeds: Vec<Vec<u8>> = SEEDS.iter().map(|s| data(s)).collect();
    let config = Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let (cases, errors) = (Cell::new(0usize), Cell::new(0usize));
    let strategy = (0..SEEDS.len(), prop::collection::vec(mutation(), 1..4));
    let result = runner.run(&strategy, |(seed, muts)| {
        cases.set(cases.get() + 1);
        let mut b = seeds[seed].clone();
        for m in &muts {
            if b.is_empty() {
                break;
            }
            b = apply(&b, m);
        }
        if let Some(msg) = exercise(&b) {
            errors.set(errors.get() + 1);
            assert_located(&msg);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (c, e) = (cases.get(), errors.get());
    println!("{c} mutated files, {e} rejected with located errors");
    assert_eq!(c, CASES as usize, "cases run");
    assert!(e >= c / 4 && e < c, "{e} of {c} rejected");
}

#[test]
fn seeds_parse() {
    for s in SEEDS {
        assert_eq!(exercise(&data(s)), None, "{s}");
    }
}

#[test]
fn specific_malformations_are_located() {
    let hs071 = data("samples/hs071.pyomo610.nl");
    let text = String::from_utf8(hs071.clone()).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated header",
            hs071[..200].to_vec(),
            "file ends inside the header",
        ),
        (
            "truncated body",
            hs071[..hs071.len() * 3 / 4].to_vec(),
            "file ends",
        ),
        (
            "unknown opcode",
            text.replacen("\no2\n", "\no7\n", 1).into_bytes(),
            "unknown opcode o7",
        ),
        (
            "bad number",
            text.replacen("\nn", "\nn1.2.3x", 1).into_bytes(),
            "expected a number",
        ),
        (
            "wrong counts",
            text.replacen(" 4 2 1 0 1", " 5 2 1 0 1", 1).into_bytes(),
            "line 57",
        ),
        ("empty", Vec::new(), "line 1: empty file"),
        (
            "binary garbage",
            vec![0xde, 0xad, 0xbe, 0xef, 0, 1, 2, 3],
            "line 1: not an .nl file",
        ),
    ];
    for (what, bytes, expect) in cases {
        let msg = exercise(&bytes).unwrap_or_else(|| panic!("{what}: parsed"));
        assert_located(&msg);
        assert!(msg.contains(expect), "{what}: {msg}");
        println!("{what}: {msg}");
    }
    // Binary: truncate inside the body and flip a segment letter.
    let bin = data("samples/nlwriter2/ex_binary.nl");
    let msg = exercise(&bin[..bin.len() - 5]).expect("truncated binary parsed");
    assert!(msg.starts_with("byte offset"), "{msg}");
    println!("truncated binary: {msg}");
}
