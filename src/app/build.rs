//! From a problem file to a [`Model`]: the system, its task and the OCP, with the dimension
//! chosen at run time from a registry of `N = 1..=`[`MAX_DOF`].

use super::model::{EndEffector, Goal, Model, ModelImpl, Units};
use super::model_check::{check_input_matrix, check_model_at, ExpressionTexts};
use crate::dmoc::{OcpSpec, PathSpec};
use crate::error::Error;
use crate::mechanics::cart_pole::{pole_tip, CartPole};
use crate::mechanics::frame_path::FramePath;
use crate::mechanics::robot_arm::{inverse_kinematics, tip, tip_velocity, TipTask, TwoLinkArm};
use crate::mechanics::symbolic::{Entry, SymbolicPath, SymbolicSpec, SymbolicSystem, SymbolicTask};
use crate::mechanics::urdf::{
    FinalVelocity, FrameTask, ModelSummary, UrdfLimits, UrdfOptions, UrdfSystem,
};
use crate::mechanics::{ConfigurationTask, Either, LagrangianSystem, Named, Task};
use crate::problem_file::{LimitsSource, ProblemFile, Scalar, SystemSpec};

/// Largest number of degrees of freedom (the registry instantiates the pipeline for every
/// `N ≤ MAX_DOF`).
pub const MAX_DOF: usize = 12;

/// The system of every `lagrangian` and `urdf` problem file: with [`FileTask`], one compiled
/// pipeline per dimension for both kinds (see [`Either`]).
type FileSystem = Either<SymbolicSystem, UrdfSystem>;

/// The terminal task of every `lagrangian` and `urdf` problem file: expressions or a
/// configuration for the former, a frame position or a configuration for the latter.
type FileTask<const N: usize> = Either<
    Either<SymbolicTask, Named<ConfigurationTask<N>>>,
    Either<FrameTask, ConfigurationTask<N>>,
>;

/// Run `$body` with `$N` a constant equal to the runtime dimension `$n`.
macro_rules! with_dof {
    ($n:expr, |$N:ident| $body:expr) => {
        match $n {
            1 => {
                const $N: usize = 1;
                $body
            }
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            9 => {
                const $N: usize = 9;
                $body
            }
            10 => {
                const $N: usize = 10;
                $body
            }
            11 => {
                const $N: usize = 11;
                $body
            }
            12 => {
                const $N: usize = 12;
                $body
            }
            n => Err(Error::InvalidProblem(format!(
                "a system with {n} degrees of freedom: dmoc supports 1..={MAX_DOF}"
            ))),
        }
    };
}

fn arm_tip(q: &[f64], qdot: &[f64], p: &[f64]) -> [f64; 4] {
    let (q, v) = ([q[0], q[1]], [qdot[0], qdot[1]]);
    let (x, w) = (tip(&q, p), tip_velocity(&q, &v, p));
    [x[0], x[1], w[0], w[1]]
}

fn cart_pole_tip(q: &[f64], qdot: &[f64], p: &[f64]) -> [f64; 4] {
    pole_tip(&[q[0], q[1]], &[qdot[0], qdot[1]], p)
}

/// `v` when it is given with `len` entries; an error naming `key` otherwise (a problem file
/// that did not go through `ProblemFile::validate`, or a library caller's).
fn required<'a>(v: Option<&'a [f64]>, key: &str, len: usize) -> Result<&'a [f64], Error> {
    match v {
        Some(v) if v.len() == len => Ok(v),
        Some(v) => Err(Error::InvalidProblem(format!(
            "{key} needs {len} entries, found {}",
            v.len()
        ))),
        None => Err(Error::InvalidProblem(format!("{key} is required here"))),
    }
}

fn array<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v[i])
}

/// The OCP numbers of `pf` for a system with `m` controls and parameters `params`.
fn ocp_spec<const N: usize>(
    pf: &ProblemFile,
    m: usize,
    params: Vec<f64>,
    guess_final: &[f64],
    urdf_limits: Option<&UrdfLimits>,
) -> Result<OcpSpec<N>, Error> {
    let o = &pf.ocp;
    let bad = |m: String| Error::InvalidProblem(m);
    let mut control_bounds = match &o.control_bounds {
        Some(b) => {
            if b.lower.len() != m {
                return Err(bad(format!(
                    "ocp.control_bounds needs {m} entries in lower and upper (one per control), found {}",
                    b.lower.len()
                )));
            }
            Some((b.lower.clone(), b.upper.clone()))
        }
        None => None,
    };
    // the URDF's limits (ocp.limits = "urdf"), narrowed by the margin δ
    let (mut q_lower, mut q_upper, mut qdot_max, mut u_limits) = (None, None, None, None);
    // the URDF's limits by default for a urdf system (`ocp.limits = "none"` drops them)
    let source = o.limits.unwrap_or(match urdf_limits {
        Some(_) => LimitsSource::Urdf,
        None => LimitsSource::None,
    });
    if source == LimitsSource::Urdf {
        let l =
            urdf_limits.ok_or_else(|| bad("ocp.limits = \"urdf\" needs a urdf system".into()))?;
        let d = o.limit_margin.unwrap_or(0.0);
        let span = |lo: f64, up: f64| {
            if (up - lo).is_finite() {
                d * (up - lo)
            } else {
                0.0
            }
        };
        q_lower = Some(
            l.q_lower
                .iter()
                .zip(&l.q_upper)
                .map(|(&lo, &up)| lo + span(lo, up))
                .collect(),
        );
        q_upper = Some(
            l.q_upper
                .iter()
                .zip(&l.q_lower)
                .map(|(&up, &lo)| up - span(lo, up))
                .collect(),
        );
        qdot_max = Some(
            l.qdot_max
                .iter()
                .map(|v| v * (1.0 - d))
                .collect::<Vec<f64>>(),
        );
        let e: Vec<f64> = l.effort.iter().map(|v| v * (1.0 - d)).collect();
        u_limits = Some((e.iter().map(|v| -v).collect::<Vec<f64>>(), e));
    }
    // the file's own lists override
    let sized = |key: &str,
                 v: &Option<Vec<f64>>,
                 len: usize,
                 what: &str|
     -> Result<Option<Vec<f64>>, Error> {
        match v {
            Some(v) if v.len() != len => Err(bad(format!(
                "ocp.{key} needs {len} entries (one per {what}), found {}",
                v.len()
            ))),
            v => Ok(v.clone()),
        }
    };
    if let Some(v) = sized("q_lower", &o.q_lower, N, "coordinate")? {
        q_lower = Some(v);
    }
    if let Some(v) = sized("q_upper", &o.q_upper, N, "coordinate")? {
        q_upper = Some(v);
    }
    if let Some(v) = sized("qdot_max", &o.qdot_max, N, "coordinate")? {
        qdot_max = Some(v);
    }
    let u_lower = sized("u_lower", &o.u_lower, m, "control")?;
    let u_upper = sized("u_upper", &o.u_upper, m, "control")?;
    if u_lower.is_some() || u_upper.is_some() {
        let (lo, up) =
            u_limits.unwrap_or_else(|| (vec![f64::NEG_INFINITY; m], vec![f64::INFINITY; m]));
        u_limits = Some((u_lower.unwrap_or(lo), u_upper.unwrap_or(up)));
    }
    let finite_any = |v: &[f64]| v.iter().any(|x| x.is_finite());
    if let Some((lo, up)) = u_limits.filter(|(lo, up)| finite_any(lo) || finite_any(up)) {
        control_bounds = Some((lo, up));
    }
    let q_bounds = match (q_lower, q_upper) {
        (None, None) => None,
        (lo, up) => {
            let lo = lo.unwrap_or(vec![f64::NEG_INFINITY; N]);
            let up = up.unwrap_or(vec![f64::INFINITY; N]);
            (finite_any(&lo) || finite_any(&up)).then_some((lo, up))
        }
    };
    let spec = OcpSpec {
        q0: array(&o.q0),
        qdot0: o.qdot0.as_deref().map_or([0.0; N], array),
        t_final: o.t_final,
        intervals: o.intervals,
        params,
        control_bounds,
        guess_final: array(guess_final),
        max_step_change: o.max_step_change,
        q_bounds,
        qdot_max: qdot_max.filter(|v| finite_any(v)),
        path: None,
    };
    spec.check_limits().map_err(|e| match e {
        Error::InvalidProblem(m) => bad(m.replacen("OcpSpec: ", "ocp: ", 1)),
        e => e,
    })?;
    Ok(spec)
}

/// The compiled `[[ocp.path]]` constraints of a `lagrangian` system (`None` without any).
fn path_constraints<const N: usize>(
    pf: &ProblemFile,
    coordinates: &[String],
    params: &[String],
    controls: usize,
    urdf: Option<&UrdfSystem>,
) -> Result<Option<PathSpec>, Error> {
    let path = &pf.ocp.path;
    if path.is_empty() {
        return Ok(None);
    }
    if !matches!(
        pf.system,
        SystemSpec::Lagrangian { .. } | SystemSpec::Urdf { .. }
    ) {
        return Err(Error::InvalidProblem(
            "ocp.path needs a `lagrangian` or `urdf` system".into(),
        ));
    }
    let exprs: Vec<(String, f64, f64)> = path
        .iter()
        .map(|e| {
            (
                e.expr.clone(),
                e.lower.unwrap_or(f64::NEG_INFINITY),
                e.upper.unwrap_or(f64::INFINITY),
            )
        })
        .collect();
    let f: std::sync::Arc<dyn crate::objectives::limits::PathFunction> = match urdf {
        Some(sys) => std::sync::Arc::new(
            FramePath::<N>::new(sys, coordinates, params, controls, &exprs)
                .map_err(Error::InvalidProblem)?,
        ),
        None => std::sync::Arc::new(
            SymbolicPath::new(coordinates, params, controls, &exprs)
                .map_err(Error::InvalidProblem)?,
        ),
    };
    Ok(Some(PathSpec(f)))
}

/// The model of a problem file: its system, task, coordinate names, nominal parameters,
/// initial guess, end effector and (for `ocp.limits = "urdf"`) the limits its URDF gives.
#[allow(clippy::too_many_arguments)]
fn model<S, Tk, const N: usize>(
    pf: &ProblemFile,
    sys: S,
    task: Tk,
    coordinates: Vec<String>,
    params: Vec<f64>,
    guess_final: &[f64],
    end_effector: Option<EndEffector>,
    urdf: Option<&UrdfSystem>,
    units: Units,
) -> Result<Box<dyn Model>, Error>
where
    S: LagrangianSystem<N> + Send + 'static,
    Tk: Task<N> + Send + 'static,
{
    let limits = urdf.map(UrdfSystem::limits);
    let (m, pnames) = (sys.num_controls(), sys.param_names());
    let mut spec = ocp_spec::<N>(pf, m, params, guess_final, limits.as_ref())?;
    spec.path = path_constraints::<N>(pf, &coordinates, &pnames, m, urdf)?;
    // the model must be finite (with finite derivatives) and its mass matrix positive
    // definite where the motion starts and where the initial guess goes, before any solve
    let texts = ExpressionTexts::of(pf);
    check_input_matrix(&sys, &spec.params, texts.as_ref())?;
    check_model_at(
        &sys,
        &spec.q0,
        &spec.params,
        &coordinates,
        "ocp.q0",
        texts.as_ref(),
    )?;
    if spec.guess_final != spec.q0 {
        let at = if pf.ocp.q_guess.is_some() {
            "ocp.q_guess"
        } else {
            "the initial guess's final configuration"
        };
        check_model_at(
            &sys,
            &spec.guess_final,
            &spec.params,
            &coordinates,
            at,
            texts.as_ref(),
        )?;
    }
    let o = &pf.ocp;
    // the miss's weights: Y = Σ wᵢ rᵢ²
    let dim = task.dim();
    let sqrt_weights = match &o.terminal_weights {
        None => vec![1.0; dim],
        Some(w) if w.len() != dim => {
            return Err(Error::InvalidProblem(format!(
                "ocp.terminal_weights needs {dim} entries (one per terminal residual component: {}), found {}",
                task.component_names().join(", "),
                w.len()
            )))
        }
        Some(w) => w.iter().map(|w| w.sqrt()).collect(),
    };
    // the units: the file's lists override what the system knows
    let mut units = units;
    for (key, list, len, what, into) in [
        (
            "terminal_units",
            &o.terminal_units,
            dim,
            "terminal residual component",
            &mut units.residuals,
        ),
        (
            "control_units",
            &o.control_units,
            sys.num_controls(),
            "control",
            &mut units.controls,
        ),
    ] {
        if let Some(v) = list {
            if v.len() != len {
                return Err(Error::InvalidProblem(format!(
                    "ocp.{key} needs {len} entries (one per {what}), found {}",
                    v.len()
                )));
            }
            *into = v.clone();
        }
    }
    let goal = Goal {
        configuration: task.goal().or_else(|| {
            let q = o.q_final.clone()?;
            let v = o.qdot_final.clone().unwrap_or(vec![0.0; q.len()]);
            Some((q, v))
        }),
        end_effector: match (&o.target, &o.target_velocity) {
            (Some(t), Some(v)) if t.len() == 2 && v.len() == 2 => Some([t[0], t[1], v[0], v[1]]),
            _ => None,
        },
    };
    Ok(Box::new(ModelImpl {
        name: pf.name.clone(),
        sys,
        task,
        spec,
        newton: pf.ocp.newton,
        coordinates,
        end_effector,
        goal,
        texts,
        sqrt_weights,
        units,
    }))
}

/// Build the model of a problem file (every expression parsed and checked, the dimension
/// chosen). Errors name the file.
pub fn build(pf: &ProblemFile) -> Result<Box<dyn Model>, Error> {
    build_model(pf).map_err(|e| match e {
        Error::InvalidProblem(message) if !pf.origin.is_empty() => Error::Parse {
            path: pf.origin.clone(),
            message,
        },
        e => e,
    })
}

fn build_model(pf: &ProblemFile) -> Result<Box<dyn Model>, Error> {
    let o = &pf.ocp;
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    match &pf.system {
        SystemSpec::TwoLinkArm {
            gravity,
            lengths,
            masses,
        } => {
            let params = vec![lengths[0], lengths[1], masses[0], masses[1]];
            let task = TipTask {
                target: array(required(o.target.as_deref(), "ocp.target", 2)?),
                target_velocity: array(o.target_velocity.as_deref().unwrap_or(&[0.0; 2])),
            };
            let guess = match &o.q_guess {
                Some(q) => q.clone(),
                None => {
                    let ik = inverse_kinematics(task.target, lengths[0], lengths[1]).ok_or_else(
                        || {
                            Error::InvalidProblem(format!(
                                "ocp.target = {:?} is out of the arm's reach",
                                task.target
                            ))
                        },
                    )?;
                    ik[o.ik_branch].to_vec()
                }
            };
            model::<_, _, 2>(
                pf,
                TwoLinkArm { g: *gravity },
                task,
                names(&["theta1", "theta2"]),
                params,
                &guess,
                Some(arm_tip),
                None,
                Units::of(&["rad", "rad"], &["m", "m", "m/s", "m/s"], &["N m", "N m"]),
            )
        }
        SystemSpec::CartPole {
            gravity,
            cart_mass,
            pole_mass,
            pole_length,
        } => {
            let q_final = required(o.q_final.as_deref(), "ocp.q_final", 2)?.to_vec();
            let qdot_final = o.qdot_final.clone().unwrap_or(vec![0.0; 2]);
            let task = ConfigurationTask::<2> {
                q: array(&q_final),
                qdot: array(&qdot_final),
            };
            let guess = o.q_guess.clone().unwrap_or(q_final);
            model::<_, _, 2>(
                pf,
                CartPole { g: *gravity },
                task,
                names(&["x", "theta"]),
                vec![*cart_mass, *pole_mass, *pole_length],
                &guess,
                Some(cart_pole_tip),
                None,
                Units::of(&["m", "rad"], &["m", "rad", "m/s", "rad/s"], &["N"]),
            )
        }
        SystemSpec::Lagrangian {
            coordinates,
            parameters,
            mass_matrix,
            potential,
            input_matrix,
            angles,
        } => {
            // a declared angle is in rad (and is wound in the search for classes)
            let coordinate_units: Vec<String> = coordinates
                .iter()
                .map(|c| if angles.contains(c) { "rad" } else { "" }.to_string())
                .collect();
            let spec = SymbolicSpec {
                coordinates: coordinates.clone(),
                parameters: parameters.iter().map(|(k, v)| (k.clone(), *v)).collect(),
                mass_matrix: mass_matrix
                    .iter()
                    .map(|r| r.iter().map(Scalar::text).collect())
                    .collect(),
                potential: potential.text(),
                input_matrix: input_matrix
                    .iter()
                    .map(|r| {
                        r.iter()
                            .map(|e| match e {
                                Scalar::Number(v) => Entry::Number(*v),
                                Scalar::Expr(s) => Entry::Expr(s.clone()),
                            })
                            .collect()
                    })
                    .collect(),
            };
            let sys = SymbolicSystem::new(&spec).map_err(|e| Error::InvalidProblem(e.message))?;
            let pnames: Vec<String> = parameters.keys().cloned().collect();
            let guess = o
                .q_guess
                .clone()
                .or_else(|| o.q_final.clone())
                .unwrap_or_else(|| o.q0.clone());
            let params = sys.nominal_params().to_vec();
            let n = sys.dof();
            let m = input_matrix.first().map_or(0, |r| r.len());
            match (&o.terminal, &o.q_final) {
                (Some(t), _) => {
                    let names = o
                        .terminal_names
                        .clone()
                        .unwrap_or_else(|| (0..t.len()).map(|i| format!("r{i}")).collect());
                    let task = SymbolicTask::new(coordinates, &pnames, t)
                        .map_err(Error::InvalidProblem)?
                        .named(names);
                    with_dof!(n, |N| model::<FileSystem, FileTask<N>, N>(
                        pf,
                        Either::First(sys),
                        Either::First(Either::First(task)),
                        coordinates.clone(),
                        params,
                        &guess,
                        None,
                        None,
                        Units {
                            coordinates: coordinate_units,
                            ..Units::unknown(n, t.len(), m)
                        }
                    ))
                }
                (None, Some(qf)) => {
                    // q_K = q_final, q̇_K = q̇_final, named after the coordinates
                    let qf = required(Some(qf), "ocp.q_final", n)?.to_vec();
                    let vf = o.qdot_final.clone().unwrap_or(vec![0.0; n]);
                    let vf = required(Some(&vf), "ocp.qdot_final", n)?.to_vec();
                    let mut names = coordinates.clone();
                    names.extend(coordinates.iter().map(|c| format!("{c}_dot")));
                    with_dof!(n, |N| model::<FileSystem, FileTask<N>, N>(
                        pf,
                        Either::First(sys),
                        Either::First(Either::Second(Named {
                            task: ConfigurationTask::<N> {
                                q: array(&qf),
                                qdot: array(&vf),
                            },
                            names,
                        })),
                        coordinates.clone(),
                        params,
                        &guess,
                        None,
                        None,
                        Units {
                            // q_K − q_final and q̇_K − q̇_final
                            residuals: coordinate_units
                                .iter()
                                .cloned()
                                .chain(coordinate_units.iter().map(|u| match u.as_str() {
                                    "" => String::new(),
                                    u => format!("{u}/s"),
                                }))
                                .collect(),
                            coordinates: coordinate_units,
                            ..Units::unknown(n, 2 * n, m)
                        }
                    ))
                }
                (None, None) => Err(Error::InvalidProblem(
                    "[ocp] needs `terminal` (residual expressions) or `q_final` for a \
                     lagrangian system"
                        .into(),
                )),
            }
        }
        SystemSpec::Urdf { file, .. } => urdf_model(pf, file),
    }
}

/// Read the URDF file at `path` and build its system; errors name the file.
fn urdf_system(path: &std::path::Path, opts: &UrdfOptions) -> Result<UrdfSystem, Error> {
    let named =
        |e: String| Error::InvalidProblem(format!("system.file = \"{}\": {e}", path.display()));
    let robot = crate::urdf::Robot::load(path).map_err(|e| named(e.to_string()))?;
    UrdfSystem::new(robot, opts).map_err(|e| named(e.message))
}

/// The model of a URDF robot at `(q, q̇)` (default: zero), nominal parameters (`dmoc model`):
/// from a URDF file (gravity `(0, 0, −9.81)`, no payload) or a problem file of kind `urdf`
/// (its gravity, payload and frame); `frame` overrides the frame.
pub fn urdf_summary(
    source: &std::path::Path,
    frame: Option<&str>,
    q: Option<&[f64]>,
    qdot: Option<&[f64]>,
) -> Result<ModelSummary, Error> {
    let is_toml = source.extension().is_some_and(|e| e == "toml");
    let (sys, origin) = if is_toml {
        let pf = ProblemFile::load(source)?;
        let SystemSpec::Urdf { file, .. } = &pf.system else {
            return Err(Error::Parse {
                path: source.display().to_string(),
                message: format!(
                    "dmoc model reads URDF systems; this file's system is `{}`",
                    pf.system.kind_name()
                ),
            });
        };
        let mut opts = urdf_options(&pf).expect("a urdf system");
        opts.parameters = Vec::new();
        if let Some(f) = frame {
            opts.frame = Some(f.to_string());
        }
        let sys = urdf_system(&pf.path_of(file), &opts).map_err(|e| match e {
            Error::InvalidProblem(message) => Error::Parse {
                path: pf.origin.clone(),
                message,
            },
            e => e,
        })?;
        (sys, pf.origin.clone())
    } else {
        let opts = UrdfOptions {
            frame: frame.map(str::to_string),
            ..UrdfOptions::default()
        };
        let file = source.display().to_string();
        (urdf_system(source, &opts)?, file)
    };
    let n = sys.dof();
    for (key, v) in [("--q", q), ("--qdot", qdot)] {
        if let Some(v) = v {
            if v.len() != n {
                return Err(Error::InvalidProblem(format!(
                    "{origin}: {key} needs {n} values (one per movable joint: {:?}), found {}",
                    sys.joint_names(),
                    v.len()
                )));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(Error::InvalidProblem(format!(
                    "{key}: {x} is not a finite number"
                )));
            }
        }
    }
    let zero = vec![0.0; n];
    let (q, qdot) = (q.unwrap_or(&zero), qdot.unwrap_or(&zero));
    with_dof!(n, |N| Ok(sys.summary::<N>(&array(q), &array(qdot))))
}

/// The model of a `urdf` system: read the file, resolve the parameter names (`payload.mass`
/// and the uncertain ones), check the sizes the schema could not (the dimension is the
/// file's) and pick the task (`ocp.target` for the frame, else `ocp.q_final`).
/// The [`UrdfOptions`] of a problem file's `urdf` system (`None` for other kinds): frame,
/// gravity, actuated and locked joints, payload, the uncertain parameters.
fn urdf_options(pf: &ProblemFile) -> Option<UrdfOptions> {
    let SystemSpec::Urdf {
        frame,
        gravity,
        actuated,
        payload,
        locked,
        ..
    } = &pf.system
    else {
        return None;
    };
    Some(UrdfOptions {
        frame: frame.clone(),
        gravity: *gravity,
        actuated: actuated.clone(),
        payload: *payload,
        parameters: pf
            .uncertainty
            .iter()
            .flat_map(|u| u.parameters.iter().map(|p| p.name.clone()))
            .collect(),
        locked: locked
            .iter()
            .flatten()
            .map(|(k, v)| (k.clone(), *v))
            .collect(),
    })
}

fn urdf_model(pf: &ProblemFile, file: &str) -> Result<Box<dyn Model>, Error> {
    let o = &pf.ocp;
    let opts = urdf_options(pf).expect("a urdf system");
    let sys = urdf_system(&pf.path_of(file), &opts)?;
    let n = sys.dof();
    let sizes = [
        ("ocp.q0", Some(&o.q0)),
        ("ocp.qdot0", o.qdot0.as_ref()),
        ("ocp.q_guess", o.q_guess.as_ref()),
        ("ocp.q_final", o.q_final.as_ref()),
        ("ocp.qdot_final", o.qdot_final.as_ref()),
    ];
    for (key, v) in sizes {
        if let Some(v) = v {
            if v.len() != n {
                return Err(Error::InvalidProblem(format!(
                    "{key} needs {n} entries (one per movable joint of the URDF: {:?}), found {}",
                    sys.joint_names(),
                    v.len()
                )));
            }
        }
    }
    let coordinates = sys.joint_names();
    let params = sys.nominal_params().to_vec();
    let joint = sys.joint_units();
    let urdf = sys.clone();
    let rates: Vec<String> = joint.iter().map(|u| format!("{u}/s")).collect();
    let mut units = Units {
        coordinates: joint.iter().map(|u| u.to_string()).collect(),
        residuals: joint.iter().map(|u| u.to_string()).collect(),
        controls: sys.control_units().iter().map(|u| u.to_string()).collect(),
    };
    let guess = o
        .q_guess
        .clone()
        .or_else(|| o.q_final.clone())
        .unwrap_or_else(|| o.q0.clone());
    match &o.target {
        Some(t) => {
            let velocity = match (&o.target_velocity, &o.qdot_final) {
                (_, Some(v)) => FinalVelocity::Joints(v.clone()),
                (Some(v), None) => FinalVelocity::Frame(array(v)),
                (None, None) => FinalVelocity::Frame([0.0; 3]),
            };
            units.residuals = vec!["m".into(); 3];
            match &velocity {
                FinalVelocity::Frame(_) => units.residuals.extend(vec!["m/s".into(); 3]),
                FinalVelocity::Joints(_) => units.residuals.extend(rates.iter().cloned()),
            }
            let task = FrameTask {
                sys: sys.clone(),
                target: array(t),
                velocity,
            };
            with_dof!(n, |N| model::<FileSystem, FileTask<N>, N>(
                pf,
                Either::Second(sys),
                Either::Second(Either::First(task)),
                coordinates,
                params,
                &guess,
                None,
                Some(&urdf),
                units
            ))
        }
        None => {
            let qf = required(o.q_final.as_deref(), "ocp.q_final", n)?.to_vec();
            let vf = o.qdot_final.clone().unwrap_or(vec![0.0; n]);
            units.residuals.extend(rates.iter().cloned());
            with_dof!(n, |N| model::<FileSystem, FileTask<N>, N>(
                pf,
                Either::Second(sys),
                Either::Second(Either::Second(ConfigurationTask::<N> {
                    q: array(&qf),
                    qdot: array(&vf),
                })),
                coordinates,
                params,
                &guess,
                None,
                Some(&urdf),
                units
            ))
        }
    }
}
