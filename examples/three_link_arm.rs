//! A three-link arm written in Rust against the public API: DMOC, then a robust front.
//!
//! Absolute angles `a_i` of uniform rods (mass 1 kg, lengths `L_i` uncertain around 1 m),
//! torques at the three joints; the arm swings from hanging down to upright at rest in 1 s.
//! (`problems/three_link.toml` builds the same system from expressions instead.)
//! Run: `cargo run --release --example three_link_arm`.
use dmoc::ad::Real;
use dmoc::app::ModelImpl;
use dmoc::dmoc::OcpSpec;
use dmoc::error::Error;
use dmoc::mechanics::{ConfigurationTask, LagrangianSystem};
use dmoc::moo::{FrontMethod, ParetoSettings};
use dmoc::uncertainty::{Distribution, SampleRule, UncertainParameter, UncertaintySpec};
use dmoc::Problem;

/// `(m_i/2 + Σ_{k>i} m_k)` and `(m_i/3 + Σ_{k>i} m_k)` for unit masses.
const HALF: [f64; 3] = [2.5, 1.5, 0.5];
const THIRD: [f64; 3] = [7.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0];

/// Parameters `p = (L1, L2, L3)`.
struct Arm3;
impl LagrangianSystem<3> for Arm3 {
    fn num_controls(&self) -> usize {
        3
    }
    fn param_names(&self) -> Vec<String> {
        ["L1", "L2", "L3"].map(String::from).to_vec()
    }
    /// `M_ii = THIRD_i L_i²`, `M_ij = HALF_max(i,j) L_i L_j cos(a_i − a_j)`.
    fn mass_matrix<T: Real>(&self, a: &[T; 3], p: &[f64]) -> [[T; 3]; 3] {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| match i == j {
                true => T::cst(THIRD[i] * p[i] * p[i]),
                false => (a[i] - a[j]).cos() * (HALF[i.max(j)] * p[i] * p[j]),
            })
        })
    }
    /// `V = g Σ HALF_i L_i sin(a_i)`.
    fn potential<T: Real>(&self, a: &[T; 3], p: &[f64]) -> T {
        (0..3).fold(T::cst(0.0), |v, i| v + a[i].sin() * (9.81 * HALF[i] * p[i]))
    }
    /// Joint torques: `u_i` acts on link `i` and, reversed, on link `i + 1`.
    fn input_matrix(&self, _p: &[f64], b: &mut [f64]) {
        b.copy_from_slice(&[1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0]);
    }
}

fn main() -> Result<(), Error> {
    let (down, up) = (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
    let spec = OcpSpec::from_rest([down; 3], [up; 3], 1.0, 40, vec![1.0; 3]);
    let task = ConfigurationTask {
        q: [up; 3],
        qdot: [0.0; 3],
    };
    let problem = Problem::from_model(ModelImpl::new("three_link_rust", Arm3, task, spec));
    let det = problem.ocp()?;
    println!(
        "DMOC: {}, J1 = {:.4}, {} iterations",
        det.status, det.j1, det.iterations
    );
    // L_i uniform on [0.995, 1.005], a 2 x 2 x 2 Gauss rule
    let uniform = Distribution::Uniform {
        lower: 0.995,
        upper: 1.005,
    };
    let parameters = ["L1", "L2", "L3"].map(|name| UncertainParameter {
        name: name.into(),
        distribution: uniform,
        nodes: 2,
    });
    let spec = UncertaintySpec::new(SampleRule::Gauss, parameters.to_vec());
    let pareto = ParetoSettings {
        points: 8,
        ..Default::default()
    };
    let problem = problem.with_uncertainty(&spec)?.with_pareto(pareto)?;
    let front = problem.front(FrontMethod::ReferencePoint)?;
    let d = &front.deterministic;
    println!(
        "deterministic controls: J1 = {:.4}, J2 = {:.4e}",
        d.j1, d.j2
    );
    for p in &front.points {
        println!("J1 = {:9.4}  J2 = {:.4e}", p.j1, p.j2);
    }
    for p in &front.failed {
        println!("failed: {}", p.note.as_deref().unwrap_or("-"));
    }
    Ok(())
}
