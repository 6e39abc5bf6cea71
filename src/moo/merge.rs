//! The global front: the fronts of several homotopy classes merged into one non-dominated
//! front (`dmoc pareto --global`).
//!
//! Every class's front is a local front: non-dominated among the motions of its class. The
//! global front keeps a point `p` of class `c` unless a point of another class dominates it
//! (`J1' ≤ J1`, `J2' ≤ J2`, one of them strictly); a removed point is listed in
//! [`FrontState::dominated_by_class`] with a class that dominates it. The global
//! front's normalization and deterministic point are those of the first front given (the
//! best class: the global deterministic optimum); the targets are renormalized with it.

use super::indicators::dominates;
use super::state::{indicators_of, ClassDominated, FrontClass, FrontQuality, FrontState};
use crate::error::Error;

/// Merge `fronts` (`(class, front)`, the best class first) into the global front, with the
/// table `classes` (every class found, indexed by `class`; each class with a front gets its
/// counts filled in).
pub fn merge_class_fronts(
    fronts: &[(usize, FrontState)],
    mut classes: Vec<FrontClass>,
) -> Result<FrontState, Error> {
    let Some((_, base)) = fronts.first() else {
        return Err(Error::InvalidProblem(
            "a global front needs the front of at least one class".into(),
        ));
    };
    if let Some((c, _)) = fronts.iter().find(|(c, _)| *c >= classes.len()) {
        return Err(Error::InvalidProblem(format!(
            "class {c} is not in the table of {} classes",
            classes.len()
        )));
    }
    let all: Vec<(usize, &super::ParetoPoint)> = fronts
        .iter()
        .flat_map(|(c, s)| s.points.iter().map(move |p| (*c, p)))
        .collect();
    let mut merged = base.clone();
    merged.points.clear();
    merged.failed.clear();
    merged.dominated_by_class.clear();
    for &(c, p) in &all {
        let by = all
            .iter()
            .find(|&&(d, q)| d != c && dominates([q.j1, q.j2], [p.j1, p.j2]));
        match by {
            Some(&(d, _)) => merged.dominated_by_class.push(ClassDominated {
                class: c,
                by_class: d,
                j1: p.j1,
                j2: p.j2,
            }),
            None => {
                let mut p = p.clone();
                p.class = Some(c);
                p.target_normalized = merged.normalization.apply(p.target);
                merged.points.push(p);
            }
        }
    }
    merged
        .points
        .sort_by(|a, b| a.j1.total_cmp(&b.j1).then(a.j2.total_cmp(&b.j2)));
    for (c, s) in fronts {
        merged.failed.extend(s.failed.iter().map(|f| {
            let mut f = f.clone();
            f.class = Some(*c);
            f
        }));
        let row = &mut classes[*c];
        row.points = s.points.len();
        row.kept = merged.points.iter().filter(|p| p.class == Some(*c)).count();
        row.evaluations = s.sample_passes.iter().sum();
    }
    let sum = |f: &dyn Fn(&FrontState) -> f64| fronts.iter().map(|(_, s)| f(s)).sum::<f64>();
    merged.timing.total_s = sum(&|s| s.timing.total_s);
    merged.timing.deterministic_s = sum(&|s| s.timing.deterministic_s);
    merged.timing.per_point_s = merged.timing.total_s / merged.points.len().max(1) as f64;
    merged.sample_passes = [0, 1, 2].map(|k| fronts.iter().map(|(_, s)| s.sample_passes[k]).sum());
    merged.complete = fronts.iter().all(|(_, s)| s.complete);
    merged.directions_done = [merged.complete; 2];
    merged.stop = fronts.iter().find_map(|(_, s)| s.stop);
    merged.progress = None;
    merged.fingerprint = None;
    merged.quality = base.quality.as_ref().map(|q| FrontQuality {
        method: q.method,
        indicators: indicators_of(&merged),
        sample_passes: merged.sample_passes,
        evaluations: fronts
            .iter()
            .map(|(_, s)| s.quality.as_ref().map_or(0, |q| q.evaluations))
            .sum(),
        discarded: merged.dominated_by_class.len()
            + fronts
                .iter()
                .map(|(_, s)| s.quality.as_ref().map_or(0, |q| q.discarded))
                .sum::<usize>(),
        anchors: None,
        region: None,
    });
    merged.classes = classes;
    Ok(merged)
}
