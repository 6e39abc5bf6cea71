//! Homotopy classes of the deterministic problem: the DMOC solve from many initial guesses,
//! the optimal motions grouped into classes.
//!
//! A local NLP solver returns the local optimum of its initial guess's class. For a system
//! with angles, the final configuration `q_K` of a task given as a position is one of several
//! inverse-kinematics roots, each repeated every whole turn `2π` of every angle; motions to
//! different ones (or with different windings on the way) cannot be deformed into each other
//! without leaving the optimum's neighbourhood. The search:
//!
//! 1. **the file's guess** (the class plain `dmoc ocp` returns);
//! 2. **inverse-kinematics roots**: configurations `q` with `r(q, 0; p̄) = 0` (the task at
//!    rest), found by Levenberg–Marquardt on `‖r(q, 0; p̄)‖²` (central-difference Jacobian)
//!    from the file's guess, `q₀` and seeded random configurations; each angle of a root is
//!    moved by whole turns to lie nearest the file's guess; at most
//!    [`ClassSettings::ik_roots`] distinct roots;
//! 3. **windings**: every root shifted by `2π t`, `t ∈ {−w … w}^a` over the `a` angles
//!    (`w = turns`), in order of fewer turns (`Σ|tᵢ|`), every combination when there are at
//!    most [`ClassSettings::max_structured`] of them and one angle at a time otherwise; guesses
//!    outside the position limits are left out;
//! 4. **random guesses**: `starts` seeded guesses, `q_f` uniform within a turn and a half
//!    each way of the file's guess for an angle (within the limits where there are limits),
//!    within the limits or `±max(1, |q_f − q₀|)` for another coordinate, and a bulge halfway
//!    along the motion (`sin(πs) b`, `b` uniform in `±π` for an angle).
//!
//! Every guess is the straight interpolation `q₀ → q_f` of the nodes (with its bulge) and zero
//! controls ([`super::Model::start_point`]), solved with the problem's solver. A solve whose
//! status is a success and whose motion is one of the system ([`crate::nlp::Status::Unresolved`]
//! is not) joins the first class whose node trajectory it matches: no node coordinate differs
//! by more than `tolerance · max(1, range)`, `range` the larger of the two motions' largest
//! coordinate range. Classes are sorted by `J1`; the guesses are solved one after another in
//! a fixed order, so a search gives the same classes for any thread count.
//!
//! "Global" means the best of the classes found, not a proof: a class no guess reaches is
//! not seen.

use std::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use super::model::Model;
use super::OcpResult;
use crate::moo::FrontClass;
use crate::nlp::Status;
use crate::uncertainty::sequences::Rng;

pub use crate::config::ClassSettings;

/// An initial guess of the deterministic solve: the nodes go from `q₀` to `q_final` with a
/// bulge `bump` halfway ([`super::Model::start_point`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Guess {
    /// How the guess was made: `file`, `ik R turns (t1, …)`, `random I`, `winding …`.
    pub label: String,
    /// The final configuration the nodes go to.
    pub q_final: Vec<f64>,
    /// The bulge halfway (zeros: none).
    pub bump: Vec<f64>,
}

impl Guess {
    /// The file's own guess (`[ocp] q_guess`).
    pub fn file(model: &dyn Model) -> Self {
        Guess {
            label: "file".into(),
            q_final: model.guess_final(),
            bump: vec![0.0; model.dof()],
        }
    }

    /// Whether it is the file's own guess (solved exactly as plain `dmoc ocp`).
    pub fn is_file(&self) -> bool {
        self.label == "file"
    }
}

/// One class: its best motion, how many guesses landed there.
#[derive(Debug, Clone, Serialize)]
pub struct Class {
    /// The final configuration of its motion.
    pub q_final: Vec<f64>,
    /// Whole turns of each angle of `q_final` from the file's class (0 for other
    /// coordinates; absent when the file's guess found no class).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turns: Option<Vec<i64>>,
    /// The control effort `J1 = h/2 Σ|u_k|²`.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// `J2` (the mean miss over the samples) at this class's deterministic controls, when
    /// the problem has an `[uncertainty]` and every sample can be simulated there.
    #[serde(rename = "J2_at_deterministic")]
    pub j2_at_deterministic: Option<f64>,
    /// Why `J2_at_deterministic` is absent, when the problem has samples.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub j2_note: Option<String>,
    /// The solver's status of its motion.
    pub status: Status,
    /// Iterations of that solve.
    pub iterations: usize,
    /// How many guesses landed in the class.
    pub starts: usize,
    /// The first guess that landed there (solving from it gives this motion).
    pub guess: Guess,
    /// The solve.
    #[serde(skip)]
    pub solution: OcpResult,
}

/// A guess that gave no class.
#[derive(Debug, Clone, Serialize)]
pub struct Miss {
    /// The guess's label.
    pub label: String,
    /// The status (or the error) of its solve.
    pub outcome: String,
}

/// The classes of a problem ([`super::Problem::classes`]).
#[derive(Debug, Clone, Serialize)]
pub struct ClassReport {
    /// The problem's name.
    pub problem: String,
    /// The coordinates' names.
    pub coordinates: Vec<String>,
    /// Which coordinates are angles.
    pub angles: Vec<bool>,
    /// The classes, by increasing `J1`.
    pub classes: Vec<Class>,
    /// The index in `classes` of the file's own guess's class.
    pub file_class: Option<usize>,
    /// Guesses solved.
    pub guesses: usize,
    /// Guesses that gave no class (failed, not a motion of the system).
    pub no_class: Vec<Miss>,
    /// The settings of the search.
    pub settings: ClassSettings,
}

impl ClassReport {
    /// The best class (lowest `J1`).
    pub fn best(&self) -> Option<&Class> {
        self.classes.first()
    }

    /// The `classes` table of a global front (`front.json`): every class, with no front yet.
    pub fn front_table(&self) -> Vec<FrontClass> {
        self.classes
            .iter()
            .map(|c| FrontClass {
                q_final: c.q_final.clone(),
                j1: c.j1,
                j2_at_deterministic: c.j2_at_deterministic,
                status: c.status,
                starts: c.starts,
                front: None,
                points: 0,
                kept: 0,
                evaluations: 0,
            })
            .collect()
    }

    /// The classes to compute fronts in: those whose deterministic point `(J1, J2)` no other
    /// class's dominates (`J2` unknown counts as `∞`), then the others, by `J1`; at most `k`
    /// (`None`: the non-dominated ones, at most 4). A class whose `(J1, J2)` equals an
    /// earlier one's to 1e-8 (relative; a mirror image of a symmetric system) is left out.
    pub fn promising(&self, k: Option<usize>) -> Vec<usize> {
        let point = |c: &Class| [c.j1, c.j2_at_deterministic.unwrap_or(f64::INFINITY)];
        let dominated = |i: usize| {
            let a = point(&self.classes[i]);
            self.classes.iter().enumerate().any(|(j, c)| {
                let b = point(c);
                j != i && b[0] <= a[0] && b[1] <= a[1] && (b[0] < a[0] || b[1] < a[1])
            })
        };
        // a class with the same deterministic objectives as one before it (a mirror image)
        // has the same front: only the first counts
        let twin = |i: usize| {
            let a = point(&self.classes[i]);
            (0..i).any(|j| {
                let b = point(&self.classes[j]);
                (0..2).all(|k| {
                    a[k] == b[k] || (a[k] - b[k]).abs() <= 1e-8 * a[k].abs().max(b[k].abs())
                })
            })
        };
        let distinct: Vec<usize> = (0..self.classes.len()).filter(|&i| !twin(i)).collect();
        let (mut first, rest): (Vec<usize>, Vec<usize>) =
            distinct.into_iter().partition(|&i| !dominated(i));
        let cap = k.unwrap_or(first.len().min(4));
        first.extend(rest);
        first.truncate(cap);
        first
    }
}

/// The guesses of a search, in the order they are solved (the file's first).
pub(crate) fn guesses(model: &dyn Model, s: &ClassSettings) -> Vec<Guess> {
    let file = Guess::file(model);
    let roots = ik_roots(model, s);
    let mut out = vec![file.clone()];
    let angles = angle_indices(model);
    let bounds = model.position_bounds();
    let inside = |q: &[f64]| {
        bounds.as_ref().is_none_or(|(lo, up)| {
            q.iter()
                .zip(lo.iter().zip(up))
                .all(|(v, (l, u))| *l <= *v && *v <= *u)
        })
    };
    let mut structured = Vec::new();
    'outer: for t in windings(angles.len(), s.turns, s.max_structured) {
        for (r, root) in roots.iter().enumerate() {
            let mut q = root.clone();
            for (&i, &ti) in angles.iter().zip(&t) {
                q[i] += TAU * ti as f64;
            }
            if q == file.q_final || !inside(&q) {
                continue;
            }
            if structured.len() == s.max_structured {
                break 'outer;
            }
            let turns: Vec<String> = t.iter().map(|v| v.to_string()).collect();
            structured.push(Guess {
                label: format!("ik {r} turns ({})", turns.join(", ")),
                q_final: q,
                bump: vec![0.0; model.dof()],
            });
        }
    }
    out.extend(structured);
    let mut rng = Rng::new(s.seed);
    for i in 0..s.starts {
        let (q, b) = random_guess(model, &angles, bounds.as_ref(), &mut rng);
        out.push(Guess {
            label: format!("random {i}"),
            q_final: q,
            bump: b,
        });
    }
    out
}

/// The guesses of the check after a plain solve `det`: the other inverse-kinematics roots,
/// then one turn of one angle each way, at most `s.check_starts`.
pub(crate) fn check_guesses(model: &dyn Model, det: &OcpResult, s: &ClassSettings) -> Vec<Guess> {
    let angles = angle_indices(model);
    if angles.is_empty() || s.check_starts == 0 {
        return Vec::new();
    }
    let tol = s.tolerance * 10.0;
    let settings = ClassSettings {
        ik_roots: 2,
        ..s.clone()
    };
    let mut out: Vec<Guess> = ik_roots(model, &settings)
        .into_iter()
        .filter(|r| !same_modulo_turns(r, &det.q_final, &angles, tol))
        .map(|q| Guess {
            label: "ik".into(),
            q_final: q,
            bump: vec![0.0; model.dof()],
        })
        .collect();
    let bounds = model.position_bounds();
    for &i in &angles {
        for t in [-1.0, 1.0] {
            let mut q = det.q_final.clone();
            q[i] += TAU * t;
            if bounds
                .as_ref()
                .is_some_and(|(lo, up)| q[i] < lo[i] || q[i] > up[i])
            {
                continue;
            }
            out.push(Guess {
                label: format!("winding {} {t:+}", i),
                q_final: q,
                bump: vec![0.0; model.dof()],
            });
        }
    }
    out.truncate(s.check_starts);
    out
}

/// Whether `a` and `b` agree up to whole turns of the angles (and within `tol`).
fn same_modulo_turns(a: &[f64], b: &[f64], angles: &[usize], tol: f64) -> bool {
    a.iter().zip(b).enumerate().all(|(i, (x, y))| {
        let d = x - y;
        let d = if angles.contains(&i) {
            d - TAU * (d / TAU).round()
        } else {
            d
        };
        d.abs() <= tol
    })
}

fn angle_indices(model: &dyn Model) -> Vec<usize> {
    let angles = model.angles();
    (0..model.dof())
        .filter(|&i| angles.get(i) == Some(&true))
        .collect()
}

/// The turn vectors `t ∈ {−w … w}^a` in order of `Σ|tᵢ|` (then lexicographic): all of them
/// when there are at most `cap`, else the zero vector and one angle at a time.
fn windings(a: usize, w: usize, cap: usize) -> Vec<Vec<i64>> {
    let w = w as i64;
    let all = (2 * w + 1).checked_pow(a as u32).map(|n| n as usize);
    let mut out: Vec<Vec<i64>> = match all {
        Some(n) if n <= cap.max(1) => (0..n)
            .map(|mut k| {
                (0..a)
                    .map(|_| {
                        let t = (k % (2 * w as usize + 1)) as i64 - w;
                        k /= 2 * w as usize + 1;
                        t
                    })
                    .collect()
            })
            .collect(),
        _ => {
            let mut v = vec![vec![0; a]];
            for i in 0..a {
                for t in (-w..=w).filter(|&t| t != 0) {
                    let mut e = vec![0; a];
                    e[i] = t;
                    v.push(e);
                }
            }
            v
        }
    };
    out.sort_by(|x, y| {
        let n = |v: &[i64]| v.iter().map(|t| t.abs()).sum::<i64>();
        n(x).cmp(&n(y)).then_with(|| x.cmp(y))
    });
    out
}

/// One seeded random guess (module docs, item 4).
fn random_guess(
    model: &dyn Model,
    angles: &[usize],
    bounds: Option<&(Vec<f64>, Vec<f64>)>,
    rng: &mut Rng,
) -> (Vec<f64>, Vec<f64>) {
    let (g, q0) = (model.guess_final(), model.q0());
    let mut q = g.clone();
    let mut b = vec![0.0; g.len()];
    for i in 0..g.len() {
        let (lo, up) = bounds.map_or((f64::NEG_INFINITY, f64::INFINITY), |(l, u)| (l[i], u[i]));
        let angle = angles.contains(&i);
        let half = if angle {
            1.5 * TAU
        } else {
            (g[i] - q0[i]).abs().max(1.0)
        };
        let (a, c) = if lo.is_finite() && up.is_finite() && !angle {
            (lo, up)
        } else {
            ((g[i] - half).max(lo), (g[i] + half).min(up))
        };
        q[i] = a + (c - a) * rng.uniform();
        let spread = if angle { PI } else { half };
        b[i] = spread * (2.0 * rng.uniform() - 1.0);
    }
    (q, b)
}

/// The inverse-kinematics roots (module docs, item 2), the first from the file's guess.
fn ik_roots(model: &dyn Model, s: &ClassSettings) -> Vec<Vec<f64>> {
    let g = model.guess_final();
    let angles = angle_indices(model);
    let bounds = model.position_bounds();
    let mut rng = Rng::new(s.seed ^ 0x01c0_ffee);
    let mut starts = vec![g.clone(), model.q0()];
    for _ in 0..4 * s.ik_roots {
        starts.push(random_guess(model, &angles, bounds.as_ref(), &mut rng).0);
    }
    let mut roots: Vec<Vec<f64>> = Vec::new();
    for q in starts {
        if roots.len() == s.ik_roots {
            break;
        }
        let Some(mut r) = levenberg_marquardt(model, q) else {
            continue;
        };
        for &i in &angles {
            r[i] -= TAU * ((r[i] - g[i]) / TAU).round();
        }
        if !roots.iter().any(|o| same_modulo_turns(o, &r, &[], 1e-6)) {
            roots.push(r);
        }
    }
    if roots.is_empty() {
        roots.push(g);
    }
    roots
}

/// A configuration with `r(q, 0; p̄) = 0` near `q`, if Levenberg–Marquardt finds one
/// (`‖r‖ ≤ 1e-9` within 200 iterations).
fn levenberg_marquardt(model: &dyn Model, mut q: Vec<f64>) -> Option<Vec<f64>> {
    let (n, p) = (model.dof(), model.nominal_params());
    let zero = vec![0.0; n];
    let res = |q: &[f64]| model.terminal_residual(q, &zero, p);
    let norm2 = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut r = res(&q);
    let mut f = norm2(&r);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        if !f.is_finite() {
            return None;
        }
        if f.sqrt() <= 1e-9 {
            return Some(q);
        }
        let m = r.len();
        let mut jac = nalgebra::DMatrix::<f64>::zeros(m, n);
        for i in 0..n {
            let h = 1e-6 * q[i].abs().max(1.0);
            let (mut a, mut b) = (q.clone(), q.clone());
            a[i] += h;
            b[i] -= h;
            let (ra, rb) = (res(&a), res(&b));
            for k in 0..m {
                jac[(k, i)] = (ra[k] - rb[k]) / (2.0 * h);
            }
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * nalgebra::DVector::from_column_slice(&r);
        let mut accepted = false;
        while lambda < 1e12 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                lambda *= 4.0;
                continue;
            };
            let trial: Vec<f64> = q.iter().zip(step.iter()).map(|(x, d)| x + d).collect();
            let rt = res(&trial);
            let ft = norm2(&rt);
            if ft < f {
                (q, r, f) = (trial, rt, ft);
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    (f.sqrt() <= 1e-9).then_some(q)
}

/// Whether two node trajectories are one class (module docs).
pub(crate) fn same_class(a: &[Vec<f64>], b: &[Vec<f64>], tolerance: f64) -> bool {
    let range = |q: &[Vec<f64>]| {
        let n = q.first().map_or(0, |x| x.len());
        (0..n)
            .map(|i| {
                let (lo, hi) = q
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                        (l.min(x[i]), h.max(x[i]))
                    });
                hi - lo
            })
            .fold(0.0_f64, f64::max)
    };
    let tol = tolerance * range(a).max(range(b)).max(1.0);
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.iter().zip(y).all(|(u, v)| (u - v).abs() <= tol))
}

/// Whole turns of each angle of `q` from `reference` (0 for other coordinates).
pub(crate) fn turns_from(q: &[f64], reference: &[f64], angles: &[bool]) -> Vec<i64> {
    q.iter()
        .zip(reference)
        .zip(angles)
        .map(|((a, b), &is)| {
            if is {
                ((a - b) / TAU).round() as i64
            } else {
                0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windings_are_ordered_by_turns_and_capped() {
        let all = windings(2, 1, 48);
        assert_eq!(all.len(), 9);
        assert_eq!(all[0], vec![0, 0]);
        assert!(all[1..5]
            .iter()
            .all(|t| t.iter().map(|v| v.abs()).sum::<i64>() == 1));
        // 3^6 = 729 > 48: one angle at a time
        let single = windings(6, 1, 48);
        assert_eq!(single.len(), 13);
        assert!(single
            .iter()
            .all(|t| t.iter().filter(|v| **v != 0).count() <= 1));
        assert_eq!(windings(0, 1, 48), vec![Vec::<i64>::new()]);
    }

    #[test]
    fn same_class_uses_the_motion_range() {
        let a = vec![vec![0.0, 0.0], vec![2.0, 1.0]];
        let mut b = a.clone();
        b[1][0] += 1.5e-3;
        assert!(same_class(&a, &b, 1e-3)); // range 2: tolerance 2e-3
        b[1][0] += 1e-3;
        assert!(!same_class(&a, &b, 1e-3));
        assert!(same_modulo_turns(
            &[0.1, 7.0],
            &[0.1 + TAU, 7.0 - TAU],
            &[0, 1],
            1e-9
        ));
        assert!(!same_modulo_turns(
            &[0.1, 7.0],
            &[0.1 + TAU, 7.0],
            &[1],
            1e-9
        ));
        assert_eq!(
            turns_from(&[0.1 - TAU, 3.0], &[0.1, 3.0], &[true, false]),
            vec![-1, 0]
        );
    }
}
