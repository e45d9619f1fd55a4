// The body of the `urdf` fuzz target, shared verbatim (via `include!`) with
// crates/model/tests/fuzz_corpus.rs, which replays the committed corpus through it.

/// What one input did.
#[derive(Debug, Clone, PartialEq)]
pub enum UrdfVerdict {
    /// Not UTF-8: never reaches the loader.
    NotText,
    /// Loaded (with this many degrees of freedom) and the dynamics ran without panicking.
    Loaded(usize),
    /// Rejected: the message, and whether it carries the element's line.
    Rejected {
        /// The whole error message.
        message: String,
        /// The error carries a line number.
        has_line: bool,
    },
}

/// The source name the fuzz input is loaded under (every message must start with it).
pub const URDF_SOURCE: &str = "fuzz.urdf";

/// bytes -> UTF-8 -> `Robot::from_urdf_str_named`; a robot that loads then runs every
/// dynamics entry point on one reused workspace at finite pseudo-random states, and
/// once at a NaN configuration. Panics only when a contract is broken (a panic
/// inside the library, or an error message that does not name the source).
pub fn check_urdf(data: &[u8]) -> UrdfVerdict {
    let Ok(text) = std::str::from_utf8(data) else {
        return UrdfVerdict::NotText;
    };
    match feasible_model::Robot::from_urdf_str_named(text, URDF_SOURCE) {
        Ok(robot) => {
            exercise_robot(&robot, data);
            UrdfVerdict::Loaded(robot.dof())
        }
        Err(e) => {
            let message = e.to_string();
            assert!(
                message.starts_with(URDF_SOURCE) && message.len() > URDF_SOURCE.len() + 2,
                "a rejection must name the source and the fault: {message:?}"
            );
            UrdfVerdict::Rejected {
                message,
                has_line: e.line.is_some(),
            }
        }
    }
}

fn exercise_robot(robot: &feasible_model::Robot, data: &[u8]) {
    let n = robot.dof();
    let params = robot.nominal_parameters();
    let mut ws = feasible_model::DynamicsWorkspace::new(robot);
    // Finite states in [-3, 3) from a xorshift seeded by the input.
    let mut seed = data.iter().fold(0x9e37_79b9_7f4a_7c15_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3) | 1
    });
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
    };
    let q: Vec<f64> = (0..n).map(|_| next()).collect();
    let qd: Vec<f64> = (0..n).map(|_| next()).collect();
    let tau: Vec<f64> = (0..n).map(|_| next()).collect();
    let mut out = vec![0.0; n];
    let mut m = nalgebra::DMatrix::zeros(n, n);
    // An `Err` is an answer; only a panic breaks the contract. Twice: the reused
    // workspace must not carry state that breaks the second call.
    for _ in 0..2 {
        let _ = robot.rnea(&params, &q, &qd, &tau, &mut ws, &mut out);
        let _ = robot.gravity_torque(&params, &q, &mut ws, &mut out);
        let _ = robot.coriolis_torque(&params, &q, &qd, &mut ws, &mut out);
        let _ = robot.bias_torque(&params, &q, &qd, &mut ws, &mut out);
        let _ = robot.friction_torque(&params, &qd, &mut out);
        let _ = robot.forward_dynamics(&params, &q, &qd, &tau, &mut ws, &mut out);
        let _ = robot.mass_matrix(&params, &q, &mut ws, &mut m);
        let _ = robot.kinetic_energy(&params, &q, &qd, &mut ws);
        let _ = robot.potential_energy(&params, &q, &mut ws);
    }
    // A NaN configuration: no panic (forward dynamics reports the failed Cholesky
    // factorisation; the other entry points return NaN numbers, see fuzz/README.md).
    let nan = vec![f64::NAN; n];
    let _ = robot.forward_dynamics(&params, &nan, &qd, &tau, &mut ws, &mut out);
    let _ = robot.rnea(&params, &nan, &nan, &nan, &mut ws, &mut out);
    // Linearisation at a finite point (it rejects a non-finite one itself).
    let _ = robot.linearize(&params, &q, 0.01);
    let _ = robot.linearize(&params, &nan, 0.01);
}
