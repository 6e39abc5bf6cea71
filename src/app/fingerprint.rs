//! The fingerprint of a front: everything that determines its points, stored in
//! `front.json` (`fingerprint`) and compared when a run is resumed, so that one file never
//! holds the points of two problems.
//!
//! The fingerprint is a JSON object with these keys, compared in this order
//! ([`ORDER`]; nested keys in sorted order, arrays element by element):
//!
//! | key | what | from |
//! |---|---|---|
//! | `version` | the format of the fingerprint ([`VERSION`]) | |
//! | `problem` | the problem's name | the model |
//! | `system` | the `[system]` section as read (expressions as text); a `urdf` system also `file_fnv1a64`, the digest of the URDF file's bytes | the problem file |
//! | `ocp` | the `[ocp]` section (boundary conditions, task, intervals, Newton settings) | the problem file |
//! | `uncertainty` | the `[uncertainty]` section (rule, level, count, seed, every parameter's distribution, bounds and nodes); `"given samples"` when a program set the samples itself ([`super::Problem::with_samples`]) | the problem file or the program |
//! | `model` | name, dimension, number of controls, intervals, `t_f`, coordinate and residual names, nominal parameters by name, control bounds | the built model |
//! | `samples` | number, names of the uncertain components, and `fnv1a64`: the digest of every sample's full parameter vector and weight ([`samples_digest`]) | the built samples |
//! | `pareto` | `[pareto]` as the run uses it, without `points`, `max_iter` and `max_time_s` | the run |
//! | `method` | the front method and the settings it reads: `region` (scalarizations); the NSGA-II settings but `generations`, and `box_halfwidth` (NSGA-II); none (reference point) | the run |
//! | `solver` | the solver's name and its options, without the caps `max_iter`, `max_cpu_time`, `max_time_s`, `max_evaluations` and `print_level` | the run |
//!
//! Left out on purpose: the number of points (a resumed run may ask for more; the
//! scalarizations refuse a change themselves, as it moves every point), the caps of the inner
//! solves (iterations, wall time) and of the run (`--max-time`), and output and progress
//! options — they bound the work or say where it goes, while a point that converges is the
//! same point whatever the caps. A problem built from a model written in Rust
//! ([`super::Problem::from_model`]) has `null` for `system` and `ocp` and is known by its
//! model summary only: such a program names its model differently when it changes its
//! dynamics.
//!
//! The digests are FNV-1a with 64 bits (offset basis `0xcbf29ce484222325`, prime
//! `0x100000001b3`, one byte at a time), written as 16 hexadecimal digits; numbers enter as
//! the little-endian bytes of their IEEE-754 bit patterns, counts as little-endian `u64`. The
//! hash is not cryptographic: it tells an edited problem from the saved one, it does not resist
//! a forger. Any change of a sample's bits — also one a new version of a sample rule would
//! make — is a mismatch.

use serde::Serialize;
use serde_json::{Map, Value};

use super::model::Model;
use super::run::FrontRun;
use crate::error::Error;
use crate::moo::FrontMethod;
use crate::problem_file::{ProblemFile, SystemSpec};
use crate::solver::SolverKind;
use crate::uncertainty::{Samples, UncertaintySpec};

/// The format of the fingerprint: a saved fingerprint of another version is a mismatch at
/// `version`.
pub const VERSION: u64 = 1;

/// The order in which the top-level keys are compared (the first difference is reported):
/// the problem's definition before what is derived from it.
pub const ORDER: &[&str] = &[
    "version",
    "problem",
    "system",
    "ocp",
    "uncertainty",
    "model",
    "samples",
    "pareto",
    "method",
    "solver",
];

/// FNV-1a, 64 bits, fed byte by byte.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a64(u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Fnv1a64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a64 {
    /// Feed `bytes`.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// Feed a count (`u64`, little-endian).
    pub fn write_len(&mut self, n: usize) {
        self.write(&(n as u64).to_le_bytes());
    }
    /// Feed a number's bit pattern (little-endian).
    pub fn write_f64(&mut self, v: f64) {
        self.write(&v.to_bits().to_le_bytes());
    }
    /// Feed a string: its length, then its UTF-8 bytes.
    pub fn write_str(&mut self, s: &str) {
        self.write_len(s.len());
        self.write(s.as_bytes());
    }
    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
    /// The hash so far as 16 hexadecimal digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// FNV-1a (64 bits) of `bytes`, 16 hexadecimal digits.
pub fn fnv1a64_hex(bytes: &[u8]) -> String {
    let mut h = Fnv1a64::default();
    h.write(bytes);
    h.hex()
}

/// The digest of a sample set: the tag `dmoc-samples-1`, the number of samples, then for
/// every sample its parameter count and the bits of every parameter, then the bits of every
/// weight (see the module docs for the hash).
pub fn samples_digest(samples: &Samples) -> String {
    let mut h = Fnv1a64::default();
    h.write_str("dmoc-samples-1");
    h.write_len(samples.params.len());
    for p in &samples.params {
        h.write_len(p.len());
        for &v in p {
            h.write_f64(v);
        }
    }
    h.write_len(samples.weights.len());
    for &w in &samples.weights {
        h.write_f64(w);
    }
    h.hex()
}

pub(crate) fn to_json<T: Serialize + ?Sized>(what: &str, v: &T) -> Result<Value, Error> {
    serde_json::to_value(v).map_err(|e| {
        Error::InvalidProblem(format!("cannot write the {what} into the fingerprint: {e}"))
    })
}

/// `v` (an object) without `keys`.
fn without(mut v: Value, keys: &[&str]) -> Value {
    if let Value::Object(m) = &mut v {
        for k in keys {
            m.remove(*k);
        }
    }
    v
}

/// The `system` and `ocp` keys of a problem file: its sections as read, and for a `urdf`
/// system the digest of the URDF file's bytes (`system.file_fnv1a64`).
pub fn file_parts(pf: &ProblemFile) -> Result<(Value, Value), Error> {
    let mut system = to_json("system", &pf.system)?;
    if let SystemSpec::Urdf { file, .. } = &pf.system {
        let bytes = crate::input::read_bytes(&pf.path_of(file), crate::input::InputKind::Urdf)?;
        if let Value::Object(m) = &mut system {
            m.insert("file_fnv1a64".into(), Value::from(fnv1a64_hex(&bytes)));
        }
    }
    Ok((system, to_json("ocp", &pf.ocp)?))
}

/// The `uncertainty` key of a sample rule (`null` without one).
pub fn uncertainty_part(spec: Option<&UncertaintySpec>) -> Result<Value, Error> {
    to_json("uncertainty", &spec)
}

/// The model's summary (the `model` key).
pub fn model_summary(model: &dyn Model) -> Value {
    let parameters: Map<String, Value> = model
        .param_names()
        .into_iter()
        .zip(model.nominal_params())
        .map(|(n, &v)| (n, Value::from(v)))
        .collect();
    let bounds = match model.control_bounds() {
        Some((lower, upper)) => serde_json::json!({ "lower": lower, "upper": upper }),
        None => Value::Null,
    };
    serde_json::json!({
        "name": model.name(),
        "dof": model.dof(),
        "controls": model.num_controls(),
        "intervals": model.intervals(),
        "t_final": model.t_final(),
        "coordinates": model.coordinate_names(),
        "residuals": model.residual_names(),
        "parameters": parameters,
        "control_bounds": bounds,
    })
}

/// The `samples` key.
pub fn samples_summary(samples: &Samples) -> Value {
    serde_json::json!({
        "count": samples.len(),
        "names": samples.names,
        "fnv1a64": samples_digest(samples),
    })
}

/// The keys of a run: `pareto`, `method`, `solver` (see the module docs for what is left out).
pub fn run_parts(run: &FrontRun) -> Result<Map<String, Value>, Error> {
    let mut m = Map::new();
    m.insert(
        "pareto".into(),
        without(
            to_json("pareto settings", &run.pareto)?,
            &["points", "max_iter", "max_time_s"],
        ),
    );
    let mut method = Map::new();
    method.insert("name".into(), Value::from(run.method.as_str()));
    match run.method {
        FrontMethod::ReferencePoint => {}
        m if m.is_scalarization() => {
            method.insert("region".into(), to_json("region", &run.methods.region)?);
        }
        _ => {
            method.insert(
                "nsga2".into(),
                without(
                    to_json("NSGA-II settings", &run.methods.nsga2)?,
                    &["generations"],
                ),
            );
            method.insert(
                "box_halfwidth".into(),
                Value::from(run.methods.box_halfwidth),
            );
        }
    }
    m.insert("method".into(), Value::Object(method));
    let options = match run.solver {
        SolverKind::Ipopt => to_json("Ipopt options", &run.settings.ipopt)?,
        SolverKind::Sqp => to_json("SQP options", &run.settings.sqp)?,
    };
    m.insert(
        "solver".into(),
        serde_json::json!({
            "name": run.solver,
            "options": without(
                options,
                &["max_iter", "max_cpu_time", "max_time_s", "max_evaluations", "print_level"],
            ),
        }),
    );
    Ok(m)
}

/// Where a saved fingerprint and the current one first differ.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// The key path, e.g. `system.parameters.g` or `uncertainty.parameters[0].sigma`.
    pub key: String,
    /// The saved value (JSON text, shortened), or `absent`.
    pub saved: String,
    /// The current value, as `saved`.
    pub now: String,
}

impl Difference {
    /// `KEY: SAVED in WHERE, NOW now`.
    pub fn describe(&self, saved_in: &str) -> String {
        format!(
            "{}: {} in {saved_in}, {} now",
            self.key, self.saved, self.now
        )
    }
}

/// A value for a message: its JSON text, at most 100 characters.
fn show(v: Option<&Value>) -> String {
    let Some(v) = v else {
        return "absent".into();
    };
    let t = v.to_string();
    if t.chars().count() > 100 {
        let mut s: String = t.chars().take(97).collect();
        s.push_str("...");
        s
    } else {
        t
    }
}

/// `path.key`, with the key quoted when it is not a plain name (`parameters."payload.mass"`).
fn join(path: &str, key: &str) -> String {
    let plain = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    let key = if plain {
        key.to_string()
    } else {
        Value::from(key).to_string()
    };
    if path.is_empty() {
        key
    } else {
        format!("{path}.{key}")
    }
}

fn differ(path: String, saved: Option<&Value>, now: Option<&Value>) -> Option<Difference> {
    match (saved, now) {
        (Some(Value::Object(a)), Some(Value::Object(b))) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            if path.is_empty() {
                // the top level in the documented order, other keys after them
                let rank = |k: &str| ORDER.iter().position(|o| *o == k).unwrap_or(ORDER.len());
                keys.sort_by(|x, y| (rank(x), *x).cmp(&(rank(y), *y)));
            } else {
                keys.sort();
            }
            keys.dedup();
            keys.into_iter()
                .find_map(|k| differ(join(&path, k), a.get(k), b.get(k)))
        }
        (Some(Value::Array(a)), Some(Value::Array(b))) => (0..a.len().max(b.len()))
            .find_map(|i| differ(format!("{path}[{i}]"), a.get(i), b.get(i))),
        (a, b) if a == b => None,
        (a, b) => Some(Difference {
            key: if path.is_empty() {
                "(whole)".into()
            } else {
                path
            },
            saved: show(a),
            now: show(b),
        }),
    }
}

/// The first key at which `saved` and `now` differ (objects key by key in the order of the
/// module docs, arrays element by element), or `None` when they are equal.
pub fn first_difference(saved: &Value, now: &Value) -> Option<Difference> {
    differ(String::new(), Some(saved), Some(now))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_published_test_vectors() {
        // from the FNV reference (Fowler, Noll, Vo; draft-eastlake-fnv)
        assert_eq!(fnv1a64_hex(b""), "cbf29ce484222325");
        assert_eq!(fnv1a64_hex(b"a"), "af63dc4c8601ec8c");
        assert_eq!(fnv1a64_hex(b"foobar"), "85944171f73967e8");
    }

    #[test]
    fn the_samples_digest_sees_every_bit_of_parameters_and_weights() {
        let s = Samples {
            names: vec!["L".into()],
            coords: vec![vec![1.0], vec![2.0]],
            params: vec![vec![1.0, 9.81], vec![2.0, 9.81]],
            weights: vec![0.5, 0.5],
        };
        let d = samples_digest(&s);
        assert_eq!(d, samples_digest(&s.clone()));
        let mut t = s.clone();
        t.params[1][1] = f64::from_bits(9.81f64.to_bits() + 1);
        assert_ne!(samples_digest(&t), d);
        let mut t = s.clone();
        t.weights = vec![0.25, 0.75];
        assert_ne!(samples_digest(&t), d);
        // the same numbers split differently into samples
        let mut t = s.clone();
        t.params = vec![vec![1.0], vec![9.81, 2.0, 9.81]];
        assert_ne!(samples_digest(&t), d);
    }

    #[test]
    fn the_first_difference_follows_the_documented_order_and_names_the_path() {
        let saved = serde_json::json!({
            "version": 1,
            "system": {"kind": "lagrangian", "parameters": {"g": 9.81, "m": 1.0}},
            "model": {"parameters": {"g": 9.81}},
            "samples": {"fnv1a64": "aa"},
            "uncertainty": {"parameters": [{"name": "L", "sigma": 0.01}]},
        });
        let mut now = saved.clone();
        now["system"]["parameters"]["g"] = Value::from(3.0);
        now["model"]["parameters"]["g"] = Value::from(3.0);
        now["samples"]["fnv1a64"] = Value::from("bb");
        let d = first_difference(&saved, &now).unwrap();
        assert_eq!(d.key, "system.parameters.g");
        assert_eq!(
            d.describe("O/front.json"),
            "system.parameters.g: 9.81 in O/front.json, 3.0 now"
        );
        let mut now = saved.clone();
        now["uncertainty"]["parameters"][0]["sigma"] = Value::from(0.02);
        let d = first_difference(&saved, &now).unwrap();
        assert_eq!(
            (d.key.as_str(), d.saved.as_str()),
            ("uncertainty.parameters[0].sigma", "0.01")
        );
        // keys present on one side only, array lengths, dotted keys
        let mut now = saved.clone();
        now["system"]["parameters"]["h"] = Value::from(2.0);
        let d = first_difference(&saved, &now).unwrap();
        assert_eq!(
            (d.key.as_str(), d.saved.as_str(), d.now.as_str()),
            ("system.parameters.h", "absent", "2.0")
        );
        let mut now = saved.clone();
        now["uncertainty"]["parameters"]
            .as_array_mut()
            .unwrap()
            .push(Value::Null);
        assert_eq!(
            first_difference(&saved, &now).unwrap().key,
            "uncertainty.parameters[1]"
        );
        let mut now = saved.clone();
        now["model"]["parameters"] = serde_json::json!({"g": 9.81, "payload.mass": 0.5});
        assert_eq!(
            first_difference(&saved, &now).unwrap().key,
            "model.parameters.\"payload.mass\""
        );
        assert_eq!(first_difference(&saved, &saved.clone()), None);
        // a long value is shortened
        let long = Value::from("x".repeat(500));
        assert!(show(Some(&long)).len() <= 100);
    }
}
