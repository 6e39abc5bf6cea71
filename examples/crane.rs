//! A gantry crane written in Rust against the library: the deterministic DMOC solve, then a
//! Pareto front of control effort against the terminal miss when the load mass and the rope
//! length are uncertain.
//!
//! Coordinates `q = (x, θ)`: the cart's position (m) and the rope's angle from the vertical
//! (rad). With cart mass `M`, load mass `m`, rope length `L` and gravity `g`,
//!
//! ```text
//!   L(q, q̇) = ½ q̇ᵀ M(q) q̇ − V(q),   M(q) = [[M + m, m L cos θ], [m L cos θ, m L²]],
//!   V(q) = −m g L cos θ,               f = B u,  B = (1, 0)ᵀ  (a force on the cart)
//! ```
//!
//! The task: move the cart by 1 m in 2 s and arrive at rest, the load hanging still.
//! Run: `cargo run --release --example crane`.

use dmoc::ad::Real;
use dmoc::app::ModelImpl;
use dmoc::dmoc::OcpSpec;
use dmoc::mechanics::{ConfigurationTask, LagrangianSystem};
use dmoc::moo::{FrontMethod, ParetoSettings};
use dmoc::uncertainty::{SampleRule, UncertainParameter, UncertaintySpec};
use dmoc::{Error, Problem};

/// The crane; its parameters are named `M`, `m`, `L` and `g`.
struct Crane;

impl LagrangianSystem<2> for Crane {
    fn num_controls(&self) -> usize {
        1
    }
    fn param_names(&self) -> Vec<String> {
        ["M", "m", "L", "g"].map(String::from).to_vec()
    }
    fn mass_matrix<T: Real>(&self, q: &[T; 2], p: &[f64]) -> [[T; 2]; 2] {
        let (cart, load, rope) = (p[0], p[1], p[2]);
        let c = q[1].cos() * (load * rope);
        [[T::cst(cart + load), c], [c, T::cst(load * rope * rope)]]
    }
    fn potential<T: Real>(&self, q: &[T; 2], p: &[f64]) -> T {
        -(q[1].cos() * (p[1] * p[3] * p[2]))
    }
    fn input_matrix(&self, _p: &[f64], b: &mut [f64]) {
        b.copy_from_slice(&[1.0, 0.0]);
    }
}

fn main() -> Result<(), Error> {
    let spec = OcpSpec::builder()
        .t_final(2.0)
        .intervals(30)
        .q0([0.0, 0.0])
        .guess_final([1.0, 0.0])
        .param("M", 1.0)
        .param("m", 0.5)
        .param("L", 0.8)
        .param("g", 9.81)
        .build(&Crane)?;
    let task = ConfigurationTask {
        q: [1.0, 0.0],
        qdot: [0.0, 0.0],
    };
    let problem = Problem::from_model(ModelImpl::new("crane", Crane, task, spec));
    let det = problem.ocp()?;
    println!(
        "DMOC: {}, J1 = {:.4}, {} iterations",
        det.status, det.j1, det.iterations
    );

    // the load mass and the rope length are uncertain: a 3 x 3 Gauss rule
    let uncertainty = UncertaintySpec::new(
        SampleRule::Gauss,
        vec![
            UncertainParameter::normal("m", 0.5, 0.05, (0.35, 0.65), 3),
            UncertainParameter::uniform("L", (0.78, 0.82), 3),
        ],
    );
    let pareto = ParetoSettings {
        points: 6,
        ..Default::default()
    };
    let problem = problem
        .with_uncertainty(&uncertainty)?
        .with_pareto(pareto)?;
    let front = problem.front(FrontMethod::ReferencePoint)?;
    let d = &front.deterministic;
    println!(
        "{} samples; the deterministic controls: J1 = {:.4}, J2 = {:.4e}",
        front.samples, d.j1, d.j2
    );
    for p in &front.points {
        println!("J1 = {:9.4}  J2 = {:.4e}  ({})", p.j1, p.j2, p.outcome());
    }
    Ok(())
}
