//! Issue 28, item 2: a model that is not finite, or whose mass matrix is not positive
//! definite, where the motion starts (`ocp.q0`) or where the initial guess goes is refused
//! when the problem is built, before any solve, with the key of the expression, its value and
//! the configuration; the input matrix (parameters only) is checked at load time. Before,
//! these ended as "optimal" or "acceptable" solves (`1/cos(th)`: J1 6522.83 across
//! `th = π/2`; `log(th-1)`: "optimal") or as "callback jacobian returned a non-finite value
//! (NaN) at index 50".

use dmoc::Problem;

/// The pendulum of `problems/pendulum.toml` (one coordinate `th`, from 0 to π) with `edit`
/// applied to its text, built.
fn pendulum(edit: impl Fn(String) -> String) -> Result<Problem, String> {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/pendulum.toml"),
    )
    .unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit changed nothing");
    Problem::from_toml(&edited, "pendulum.toml").map_err(|e| e.to_string())
}

fn refused(edit: impl Fn(String) -> String, wants: &[&str]) {
    let e = match pendulum(edit) {
        Ok(_) => panic!("accepted; expected an error with {wants:?}"),
        Err(e) => e,
    };
    for w in wants {
        assert!(e.contains(w), "`{w}` missing from: {e}");
    }
    assert!(e.len() < 400, "{} bytes: {e}", e.len());
}

const MASS: &str = "mass_matrix = [[\"m*L^2/3\"]]";
const POTENTIAL: &str = "potential = \"-m*g*L/2*cos(th)\"";
const INPUT: &str = "input_matrix = [[1]]";

#[test]
fn the_unchanged_pendulum_builds() {
    assert!(pendulum(|t| t.replace("t_final = 2.0", "t_final = 2.00")).is_ok());
}

#[test]
fn a_potential_undefined_at_q0_is_refused_naming_key_and_configuration() {
    refused(
        |t| t.replace(POTENTIAL, "potential = \"log(th - 1)\""),
        &[
            "system.potential = \"log(th - 1)\" is NaN",
            "at ocp.q0 (th = 0)",
        ],
    );
}

#[test]
fn a_mass_matrix_negative_where_the_guess_goes_is_refused() {
    // M = cos(th) + 0.5 is -0.5 at th = π, where the motion must end
    refused(
        |t| t.replace(MASS, "mass_matrix = [[\"cos(th) + 0.5\"]]"),
        &[
            "system.mass_matrix is not positive definite",
            "th = 3.14159",
        ],
    );
    // M = 1/cos(th): -1 at π
    refused(
        |t| t.replace(MASS, "mass_matrix = [[\"1/cos(th)\"]]"),
        &[
            "system.mass_matrix is not positive definite",
            "th = 3.14159",
        ],
    );
}

#[test]
fn non_finite_values_name_the_key() {
    // the square root of a negative parameter in the input matrix, at load time
    refused(
        |t| t.replace(INPUT, "input_matrix = [[\"sqrt(-m)\"]]"),
        &[
            "system.input_matrix[0][0] = \"sqrt(-m)\" is NaN",
            "nominal parameters",
        ],
    );
    // a division by zero at the nominal parameters
    refused(
        |t| t.replace(POTENTIAL, "potential = \"-m*g/(L - 1)*cos(th)\""),
        &[
            "system.potential = \"-m*g/(L - 1)*cos(th)\" is -inf",
            "at ocp.q0",
        ],
    );
    // a literal that overflows to infinity
    refused(
        |t| t.replace(MASS, "mass_matrix = [[\"1e999*m\"]]"),
        &["system.mass_matrix[0][0] = \"1e999*m\" is inf", "at ocp.q0"],
    );
    // a derivative that is not finite where the value is: sqrt(th) at th = 0
    refused(
        |t| t.replace(POTENTIAL, "potential = \"sqrt(th)\""),
        &[
            "the derivative in th of system.potential = \"sqrt(th)\" is inf",
            "at ocp.q0 (th = 0)",
        ],
    );
}

/// Issue 28, items 2 and 3 along the motion: a model that is finite and positive definite at
/// `q0` and where the guess goes but not in between. `1 − 2 sin(th)` is negative for
/// `th ∈ (π/6, 5π/6)`, which a swing from 0 to π passes.
const BAND: &str = "(1 - 2*sin(th))";

#[test]
fn a_non_finite_value_during_the_solve_names_the_key_and_the_configuration() {
    // before: "callback `jacobian` returned a non-finite value (NaN) at index 35" only
    let p = pendulum(|t| {
        t.replace(
            POTENTIAL,
            &format!("potential = \"-m*g*L/2*cos(th) + sqrt{BAND}\""),
        )
    })
    .unwrap();
    let e = p.ocp().map(|r| r.status).unwrap_err().to_string();
    for w in [
        "system.potential = \"-m*g*L/2*cos(th) + sqrt(1 - 2*sin(th))\" is NaN",
        "of an iterate of the solver (th = ",
        "(the solver stopped: callback",
    ] {
        assert!(e.contains(w), "`{w}` missing from: {e}");
    }
    // the configuration named is inside the band where the expression is undefined
    let th: f64 = e
        .split("(th = ")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(1.0 - 2.0 * th.sin() < 0.0, "th = {th}");
}

#[test]
fn a_mass_matrix_that_loses_definiteness_along_the_solution_is_not_optimal() {
    let p =
        pendulum(|t| t.replace(MASS, &format!("mass_matrix = [[\"m*L^2/3*{BAND}\"]]"))).unwrap();
    let r = p.ocp().unwrap();
    assert_eq!(
        r.status,
        dmoc::nlp::Status::Unresolved,
        "{}",
        r.resolution.summary()
    );
    let e = r
        .resolution
        .model_error
        .clone()
        .expect("the model error named");
    assert!(
        e.contains("system.mass_matrix is not positive definite at")
            && e.contains("of the DMOC solution (th = "),
        "{e}"
    );
    assert!(r.resolution.summary().contains(&e));
}

#[test]
fn check_samples_names_a_mass_matrix_that_a_sample_makes_indefinite() {
    // nominal L = 1 keeps M = m L²/3; samples with L < 0.98 make it negative where sin(th) < 0
    let p = pendulum(|t| t.replace(MASS, "mass_matrix = [[\"m*L^2/3*(1 - 50*(L-1)*sin(th))\"]]"))
        .unwrap();
    let det = p.ocp().unwrap();
    assert!(det.status.is_success());
    let r = p.check_samples(&det.controls_flat()).unwrap();
    let named: Vec<&str> = r
        .rows
        .iter()
        .filter_map(|row| row.model_error.as_deref())
        .collect();
    assert!(!named.is_empty(), "{r:?}");
    assert!(r.failed >= named.len());
    for e in &named {
        assert!(
            e.contains("system.mass_matrix is not positive definite at node")
                && e.contains("of the simulated motion (th = "),
            "{e}"
        );
    }
    // the nominal sample (the middle one of the 7) is a motion with a positive mass matrix
    assert!(
        r.rows[3].model_error.is_none() && r.rows[3].status == "ok",
        "{:?}",
        r.rows[3]
    );
}
