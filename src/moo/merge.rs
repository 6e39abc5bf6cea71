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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::moo::{ObjectivePoint, ParetoPoint, ParetoSettings};
    use crate::nlp::Status;
    use crate::solver::SolverKind;

    fn front(det: [f64; 2], points: &[[f64; 2]], passes: usize) -> FrontState {
        let start = ObjectivePoint {
            j1: det[0],
            j2: det[1],
            controls: vec![0.0],
        };
        let mut s = FrontState::new(
            "t",
            SolverKind::Ipopt,
            1,
            ParetoSettings::default(),
            start,
            0.0,
        )
        .unwrap();
        for (k, p) in points.iter().enumerate() {
            let mut q = ParetoPoint::failed(Status::Optimal, String::new(), &[0.0], 0.0);
            (q.j1, q.j2, q.note, q.along) = (p[0], p[1], None, k as i32);
            q.target = [p[0] - 1.0, p[1] - 1.0];
            s.points.push(q);
        }
        s.sample_passes = [0, 0, passes];
        s.complete = true;
        s
    }

    fn class(j1: f64) -> FrontClass {
        FrontClass {
            q_final: vec![0.0],
            j1,
            j2_at_deterministic: Some(1.0),
            status: Status::Optimal,
            starts: 1,
            front: None,
            points: 0,
            kept: 0,
            evaluations: 0,
        }
    }

    #[test]
    fn the_merge_keeps_the_non_dominated_points_and_names_who_dominates_the_rest() {
        // class 0 dominates class 2's first point only; class 2's second point is beyond it
        let a = front([2.0, 2.0], &[[1.0, 3.0], [2.0, 2.0], [3.0, 1.5]], 30);
        let b = front([4.0, 4.0], &[[2.5, 2.5], [5.0, 0.5]], 10);
        let m = merge_class_fronts(&[(0, a), (2, b)], vec![class(2.0), class(3.0), class(4.0)])
            .unwrap();
        let kept: Vec<(f64, Option<usize>)> = m.points.iter().map(|p| (p.j1, p.class)).collect();
        assert_eq!(
            kept,
            vec![
                (1.0, Some(0)),
                (2.0, Some(0)),
                (3.0, Some(0)),
                (5.0, Some(2))
            ]
        );
        assert_eq!(m.dominated_by_class.len(), 1);
        let d = &m.dominated_by_class[0];
        assert_eq!((d.class, d.by_class, d.j1, d.j2), (2, 0, 2.5, 2.5));
        assert_eq!(
            (
                m.classes[0].points,
                m.classes[0].kept,
                m.classes[0].evaluations
            ),
            (3, 3, 30)
        );
        assert_eq!(
            (
                m.classes[2].points,
                m.classes[2].kept,
                m.classes[2].evaluations
            ),
            (2, 1, 10)
        );
        assert_eq!(m.classes[1].points, 0);
        assert_eq!(m.sample_passes, [0, 0, 40]);
        assert_eq!(m.deterministic.j1, 2.0, "the first front's start");
        // the targets renormalized with the first front's scale
        assert_eq!(m.points[3].target_normalized, [4.0 / 2.0, -0.5 / 2.0]);
        assert!(m.complete);
        assert!(merge_class_fronts(&[], vec![class(1.0)]).is_err());
        let c = front([1.0, 1.0], &[], 0);
        assert!(merge_class_fronts(&[(5, c)], vec![class(1.0)]).is_err());
    }
}
