//! [`Problem::figure_data`]: everything the figures of a front show, computed here so that
//! [`crate::report`] only draws.

use super::model::Model;
use super::Problem;
use crate::error::Error;
use crate::moo::FrontState;
use crate::report::figures::{Cloud, FigureData, PanelSpec, Series};

impl Problem {
    /// Everything the figures of a front show, computed here so that the report only draws:
    /// final-state clouds of the deterministic control and of PP1–PP3, and nominal motions of
    /// PP1–PP3. Systems with an end effector (the arm, the cart-pole) show its position and
    /// velocity, as in the paper; other systems show the terminal residual components in pairs
    /// and every coordinate over time.
    pub fn figure_data(&self, state: &FrontState) -> Result<FigureData, Error> {
        let model: &dyn Model = self.model();
        let samples = self.samples().clone();
        if samples.len() != state.samples {
            return Err(Error::InvalidProblem(format!(
                "the front has {} samples, the problem file {}",
                state.samples,
                samples.len()
            )));
        }
        let marked = crate::report::figures::marked_points(state)
            .ok_or_else(|| Error::InvalidProblem("the front has no points to plot".into()))?;
        let nominal = model.nominal_params().to_vec();
        let end_effector =
            model.end_effector(&vec![0.0; model.dof()], &vec![0.0; model.dof()], &nominal);
        // the panels and the goal in each
        let residual_names = model.residual_names();
        let (panels, trajectory_names): (Vec<PanelSpec>, Vec<String>) = match end_effector {
            Some(_) => {
                // the goal of the end effector: the arm's target, or the configuration goal mapped
                let goal = model.goal();
                let goal = match (goal.end_effector, goal.configuration) {
                    (Some(g), _) => g,
                    (None, Some((qf, vf))) => {
                        model.end_effector(&qf, &vf, &nominal).unwrap_or([0.0; 4])
                    }
                    (None, None) => [f64::NAN; 4],
                };
                (
                    vec![
                        PanelSpec {
                            what: "tip positions".into(),
                            labels: ["tip x (m)".into(), "tip y (m)".into()],
                            goal: [goal[0], goal[1]],
                        },
                        PanelSpec {
                            what: "tip velocities".into(),
                            labels: ["tip velocity x (m/s)".into(), "tip velocity y (m/s)".into()],
                            goal: [goal[2], goal[3]],
                        },
                    ],
                    vec!["tip x".into(), "tip y".into()],
                )
            }
            None => {
                let panels = residual_names
                    .chunks(2)
                    .map(|pair| {
                        let y = pair.get(1).cloned().unwrap_or_else(|| "0".into());
                        PanelSpec {
                            what: format!("residual ({}, {y})", pair[0]),
                            labels: [pair[0].clone(), y],
                            goal: [0.0, 0.0],
                        }
                    })
                    .collect();
                // the coordinates with their units where known
                let units = &model.units().coordinates;
                let names = model
                    .coordinate_names()
                    .into_iter()
                    .enumerate()
                    .map(|(i, n)| match units.get(i).filter(|u| !u.is_empty()) {
                        Some(u) => format!("{n} ({u})"),
                        None => n,
                    })
                    .collect();
                (panels, names)
            }
        };
        let project = |q: &[f64], qdot: &[f64], p: &[f64]| -> Vec<[f64; 2]> {
            match model.end_effector(q, qdot, p) {
                Some(e) => vec![[e[0], e[1]], [e[2], e[3]]],
                None => {
                    let r = model.terminal_residual(q, qdot, p);
                    r.chunks(2)
                        .map(|c| [c[0], c.get(1).copied().unwrap_or(0.0)])
                        .collect()
                }
            }
        };
        let mut obj = self.objectives()?;
        let mut cloud = |u: &[f64]| -> Result<Cloud, Error> {
            let finals = obj.final_states(u).map_err(Error::Sample)?;
            let mut panels_pts: Vec<Vec<[f64; 2]>> =
                vec![Vec::with_capacity(finals.len()); panels.len()];
            for ((q, v), p) in finals.iter().zip(&samples.params) {
                for (k, pt) in project(q, v, p).into_iter().enumerate() {
                    panels_pts[k].push(pt);
                }
            }
            Ok(Cloud { panels: panels_pts })
        };
        let deterministic = cloud(&state.deterministic.controls)?;
        let mut clouds = Vec::new();
        let mut motions = Vec::new();
        let mut controls = Vec::new();
        let (m, kk) = (model.num_controls(), model.intervals());
        let h = model.t_final() / kk as f64;
        let series = |u: &[f64]| Series {
            t: (0..=kk).map(|k| k as f64 * h).collect(),
            values: u.chunks(m).map(<[f64]>::to_vec).collect(),
        };
        for &i in &marked {
            let u = &state.points[i].controls;
            clouds.push(cloud(u)?);
            controls.push(series(u));
            let m = model.simulate(u, &nominal)?;
            let values: Vec<Vec<f64>> =
                m.q.iter()
                    .zip(&m.qdot)
                    .map(|(q, v)| match model.end_effector(q, v, &nominal) {
                        Some(e) => vec![e[0], e[1]],
                        None => q.clone(),
                    })
                    .collect();
            motions.push(Series { t: m.t, values });
        }
        drop(obj);
        let goal_values: Vec<Option<f64>> = match end_effector {
            Some(_) => vec![Some(panels[0].goal[0]), Some(panels[0].goal[1])],
            None => match model.goal().configuration {
                Some((qf, _)) => qf.into_iter().map(Some).collect(),
                None => vec![None; model.dof()],
            },
        };
        // the position limits of the coordinate curves, the controls' bounds
        let free = (f64::NEG_INFINITY, f64::INFINITY);
        let trajectory_limits = match (end_effector, model.state_limits()) {
            (None, Some(l)) => l
                .q_lower
                .iter()
                .copied()
                .zip(l.q_upper.iter().copied())
                .collect(),
            _ => vec![free; trajectory_names.len()],
        };
        let control_bounds = match model.control_bounds() {
            Some((lo, up)) => lo.into_iter().zip(up).collect(),
            None => vec![free; m],
        };
        let units = &model.units().controls;
        let control_names = (0..m)
            .map(|c| match units.get(c).filter(|u| !u.is_empty()) {
                Some(u) => format!("u{} ({u})", c + 1),
                None => format!("u{}", c + 1),
            })
            .collect();
        Ok(FigureData {
            samples,
            marked,
            panels,
            deterministic,
            clouds,
            trajectory_axis: if end_effector.is_some() {
                "tip coordinate (m)".into()
            } else {
                "coordinate".into()
            },
            trajectory_names,
            trajectory_goals: goal_values,
            motions,
            t_final: model.t_final(),
            trajectory_limits,
            controls,
            deterministic_controls: series(&state.deterministic.controls),
            control_names,
            control_bounds,
        })
    }
}
