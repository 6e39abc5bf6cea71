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
