//! Validation rules beyond the bad-file corpus: defaults, and combinations that
//! are accepted or rejected.

use std::path::{Path, PathBuf};

use feasible_scenario::{
    Algorithm, ComputeDelay, Constraints, LocalLaw, Scenario, ScenarioError, SolveMode, load_str,
};
use feasible_vocab::TerminalKind;

const BASE: &str = r#"
name = "rules"
description = "validation rules"
duration_s = 10.0

[model]
kind = "linear"
A = [[2.0, -0.96], [1.0, 0.0]]
B = [[1.0], [0.0]]
x0 = [1.0, 1.0]

[controller]
algorithm = "suboptimal-dual"
dt = 1.0
horizon = 5
mu = 0.1
Q = [1.0, 1.0]
R = 1.0
u_max = 0.5
x_max = 1.0

[plant]
kind = "linear"

[expect]
"#;

fn path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inline.toml")
}

fn ok(text: &str) -> Scenario {
    match load_str(text, path()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn err(text: &str) -> ScenarioError {
    match load_str(text, path()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn dual_mode_defaults_to_the_appendix_ellipsoid_with_lqr() {
    let s = ok(BASE);
    assert_eq!(s.controller.terminal.set, TerminalKind::Ellipsoid);
    assert_eq!(s.controller.terminal.local_law, LocalLaw::Lqr);
    assert_eq!(s.steps, 10);
}

#[test]
fn lqr_needs_neither_horizon_nor_mu_and_refuses_a_terminal_set() {
    let text = BASE
        .replace("algorithm = \"suboptimal-dual\"", "algorithm = \"lqr\"")
        .replace("horizon = 5\nmu = 0.1\n", "");
    let s = ok(&text);
    assert_eq!(s.controller.algorithm, Algorithm::Lqr);
    assert_eq!((s.controller.horizon, s.controller.mu), (1, 1.0));
    let with_terminal = text.replace(
        "[plant]",
        "[controller.terminal]\nkind = \"box\"\nhalf_widths = 0.2\n\n[plant]",
    );
    assert!(matches!(
        err(&with_terminal),
        ScenarioError::Inconsistent { .. }
    ));
}

#[test]
fn the_solve_mode_defaults_to_exact_and_is_for_suboptimal_algorithms_only() {
    assert_eq!(ok(BASE).controller.solve, SolveMode::Exact);
    for (text, mode) in [
        ("exact", SolveMode::Exact),
        ("fast", SolveMode::Fast),
        ("early", SolveMode::Early),
    ] {
        let s = ok(&BASE.replace("mu = 0.1\n", &format!("mu = 0.1\nsolve = \"{text}\"\n")));
        assert_eq!(s.controller.solve, mode, "solve = {text}");
    }
    let unknown = err(&BASE.replace("mu = 0.1\n", "mu = 0.1\nsolve = \"quick\"\n"));
    assert!(unknown.to_string().contains("quick"), "{unknown}");
    let optimal = BASE
        .replace(
            "algorithm = \"suboptimal-dual\"",
            "algorithm = \"optimal-dual\"",
        )
        .replace("mu = 0.1\n", "mu = 0.1\nsolve = \"early\"\n");
    let e = err(&optimal);
    assert!(
        matches!(&e, ScenarioError::Inconsistent { field, .. } if field == "controller.solve"),
        "{e}"
    );
    // Asking an optimal baseline for what it does anyway is accepted.
    let exact = optimal.replace("solve = \"early\"", "solve = \"exact\"");
    assert_eq!(ok(&exact).controller.solve, SolveMode::Exact);
}

#[test]
fn the_compute_delay_defaults_to_none_and_names_a_bad_value() {
    let base = ok(BASE);
    assert_eq!(base.controller.compute_delay, ComputeDelay::None);
    assert_eq!(base.controller.compute_delay.lead(), 0);
    let ahead = ok(&BASE.replace("mu = 0.1\n", "mu = 0.1\ncompute_delay = \"one-period\"\n"));
    assert_eq!(ahead.controller.compute_delay, ComputeDelay::OnePeriod);
    assert_eq!(ahead.controller.compute_delay.lead(), 1);
    let none = ok(&BASE.replace("mu = 0.1\n", "mu = 0.1\ncompute_delay = \"none\"\n"));
    assert_eq!(none.controller.compute_delay, ComputeDelay::None);
    let bad = err(&BASE.replace("mu = 0.1\n", "mu = 0.1\ncompute_delay = \"two-periods\"\n"));
    let text = bad.to_string();
    assert!(text.contains("two-periods"), "{text}");
    assert!(
        text.contains("one-period"),
        "names the accepted values: {text}"
    );
}

#[test]
fn suboptimal_algorithms_require_mu() {
    let e = err(&BASE.replace("mu = 0.1\n", ""));
    assert!(
        matches!(&e, ScenarioError::MissingField { field, .. } if field == "controller.mu"),
        "{e}"
    );
}

#[test]
fn lone_bounds_are_symmetric_and_absent_ones_unbounded() {
    let s = ok(&BASE
        .replace("u_max = 0.5", "u_min = -0.5")
        .replace("x_max = 1.0\n", ""));
    let Constraints::Box(b) = &s.controller.constraints else {
        panic!("box");
    };
    assert_eq!(
        (b.u_min.as_slice(), b.u_max.as_slice()),
        (&[-0.5][..], &[0.5][..])
    );
    assert!(b.x_min.iter().all(|v| *v == f64::NEG_INFINITY));
    assert!(b.x_max.iter().all(|v| *v == f64::INFINITY));
    // Example 1's state box: ||x||_inf <= 1 gives violation 0.5 for x = (1.5, 0).
    let s = ok(BASE);
    let b = s.controller_bounds(&[]).unwrap_or_else(|| panic!("bounds"));
    assert_eq!(b.state_violation(&[1.5, 0.0]), 0.5);
    assert_eq!(b.input_violation(&[-0.75]), 0.25);
    assert_eq!(b.state_violation(&[1.0, -1.0]), 0.0);
}

#[test]
fn a_mismatched_linear_plant_needs_both_matrices_of_the_models_shapes() {
    let text = BASE.replace(
        "[plant]\nkind = \"linear\"",
        "[plant]\nkind = \"linear\"\nA = [[2.1, -0.96], [1.0, 0.0]]\nB = [[1.0], [0.0]]  # plant",
    );
    let s = ok(&text);
    assert!(
        s.plant
            .linear
            .as_ref()
            .is_some_and(|(a, _)| a[(0, 0)] == 2.1)
    );
    let only_a = BASE.replace(
        "[plant]\nkind = \"linear\"",
        "[plant]\nkind = \"linear\"\nA = [[2.1, -0.96], [1.0, 0.0]]",
    );
    assert!(matches!(err(&only_a), ScenarioError::MissingField { .. }));
    let wrong = text.replace(
        "B = [[1.0], [0.0]]  # plant",
        "B = [[1.0, 0.0], [0.0, 1.0]]",
    );
    assert!(matches!(err(&wrong), ScenarioError::Dimension { .. }));
}

#[test]
fn output_admissible_sets_are_for_linear_models_only() {
    let linear = BASE.replace(
        "[plant]",
        "[controller.terminal]\nkind = \"output-admissible\"\n\n[plant]",
    );
    assert_eq!(
        ok(&linear).controller.terminal.set,
        TerminalKind::MaximalAdmissible
    );
    let paper = linear
        .replace("kind = \"linear\"\nA = [[2.0, -0.96], [1.0, 0.0]]\nB = [[1.0], [0.0]]\nx0 = [1.0, 1.0]", "kind = \"paper\"\nname = \"example2\"\nx0 = 1.0")
        .replace("Q = [1.0, 1.0]", "Q = 1.0")
        .replace("[plant]\nkind = \"linear\"", "[plant]\nkind = \"example2\"");
    let e = err(&paper);
    assert!(
        matches!(&e, ScenarioError::Inconsistent { field, .. } if field == "controller.terminal.kind"),
        "{e}"
    );
}

#[test]
fn the_robot_plant_step_must_divide_the_control_period() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/planar2-reach.toml"),
    )
    .unwrap_or_default();
    let robot_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/inline.toml");
    let bad = text.replace("step_s = 0.001", "step_s = 0.003");
    match load_str(&bad, &robot_path) {
        Err(e @ ScenarioError::OutOfRange { .. }) => assert_eq!(e.field(), Some("plant.step_s")),
        other => panic!("expected OutOfRange, got {other:?}"),
    }
    // Without step_s a robot plant runs at about 1 kHz: 20 substeps of 1 ms for dt = 20 ms.
    match load_str(&text.replace("step_s = 0.001\n", ""), &robot_path) {
        Ok(s) => assert_eq!((s.plant.substeps, s.plant.step_s), (20, 0.001)),
        Err(e) => panic!("{e}"),
    }
}

/// A serial chain of `n` revolute joints about y, 0.1 m links of 1 kg (a test robot).
fn chain_urdf(n: usize, effort: f64) -> String {
    let mut t = String::from("<robot name=\"chain\">\n  <link name=\"l0\"/>\n");
    for i in 1..=n {
        t.push_str(&format!(
            "  <joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
             <origin xyz=\"0 0 0.1\"/><axis xyz=\"0 1 0\"/>\
             <limit lower=\"-2\" upper=\"2\" effort=\"{effort}\" velocity=\"2\"/></joint>\n  \
             <link name=\"l{i}\"><inertial><origin xyz=\"0.05 0 0\"/><mass value=\"1\"/>\
             <inertia ixx=\"1e-3\" ixy=\"0\" ixz=\"0\" iyy=\"1e-3\" iyz=\"0\" izz=\"1e-3\"/></inertial></link>\n",
            i - 1
        ));
    }
    t.push_str("</robot>\n");
    t
}

/// A scenario for the chain written to `dir`, with `target` on every joint.
fn chain_scenario(dir: &Path, n: usize, effort: f64, target: f64, extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    std::fs::write(dir.join("chain.urdf"), chain_urdf(n, effort)).expect("write urdf");
    let v = |x: f64| format!("[{}]", vec![format!("{x}"); n].join(", "));
    let text = format!(
        r#"name = "chain"
description = "a chain of {n} joints"
duration_s = 1.0

[model]
kind = "urdf"
urdf = "chain.urdf"
target_q = {}
initial_q = {}

[controller]
algorithm = "suboptimal-dual"
dt = 0.01
horizon = 10
mu = 0.1
Q = 1.0
R = 0.01
{extra}

[plant]
kind = "analytic"

[expect]
"#,
        v(target),
        v(target)
    );
    let path = dir.join("chain.toml");
    std::fs::write(&path, text).expect("write scenario");
    path
}

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("feasible-rules-{name}-{}", std::process::id()))
}

/// The shared-memory messages carry 16 joints: a robot with more is refused when the file
/// is checked, naming the count and the limit, not when the run starts.
#[test]
fn more_joints_than_a_run_carries_are_refused_at_check_time() {
    let dir = scratch("chain17");
    let e = feasible_scenario::load(chain_scenario(&dir, 17, 100.0, 0.0, "")).expect_err("17");
    let text = e.to_string();
    assert!(
        text.contains("17 moving joints")
            && text.contains("at most 16")
            && text.contains("model.urdf"),
        "{text}"
    );
    // 16 is fine.
    let dir16 = scratch("chain16");
    feasible_scenario::load(chain_scenario(&dir16, 16, 1000.0, 0.0, "")).expect("16 joints load");
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_dir_all(dir16);
}

/// The input is u = tau - g(q*): a target whose gravity torque exceeds an effort limit
/// cannot be held, and an effort limit of 0 cannot control its joint. Both are refused by
/// validation, naming the joint and the numbers.
#[test]
fn a_target_gravity_cannot_hold_and_a_zero_effort_limit_are_refused() {
    // Two joints, both links horizontal at q = 0 (the chain points up the z axis, the links'
    // centres of mass 0.05 m along x): gravity on joint 1 is 9.81 * (1 * 0.05 + 1 * 0.05)
    // = 0.981 N m (the second link's centre is also 0.05 m off joint 1's axis in x).
    let dir = scratch("gravity");
    let path = chain_scenario(&dir, 2, 100.0, 0.0, "tau_max = [0.5, 100.0]");
    let text = feasible_scenario::load(&path)
        .expect_err("gravity")
        .to_string();
    assert!(
        text.contains("controller.tau_max")
            && text.contains("gravity needs")
            && text.contains("j1"),
        "{text}"
    );
    let path = chain_scenario(&dir, 2, 0.0, 0.0, "");
    let text = feasible_scenario::load(&path)
        .expect_err("zero effort")
        .to_string();
    assert!(text.contains("no torque cannot be controlled"), "{text}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A missing top-level key is named as itself, not under the first key of the file.
#[test]
fn a_missing_top_level_key_is_named_as_itself() {
    let text = BASE.replace("description = \"validation rules\"\n", "");
    match err(&text) {
        ScenarioError::MissingField { field, .. } => assert_eq!(field, "description"),
        other => panic!("expected a missing field, got {other}"),
    }
}

/// A horizon whose solver would not fit in memory is refused with the estimate. The
/// estimate for the 2-state, 1-input model: N (3400 * 3 + 130 * 9) bytes = 11.4 KB per
/// stage, so N = 100000 is about 1.1 GB (allowed) while a 14-state, 7-input arm at that
/// horizon would need about 12 GB.
#[test]
fn a_horizon_that_does_not_fit_in_memory_is_refused() {
    ok(&BASE.replace("horizon = 5", "horizon = 100000"));
    let dir = scratch("horizon");
    let path = chain_scenario(&dir, 7, 100.0, 0.0, "");
    let text = std::fs::read_to_string(&path)
        .expect("read")
        .replace("horizon = 10", "horizon = 100000");
    std::fs::write(&path, text).expect("write");
    let e = feasible_scenario::load(&path)
        .expect_err("too big")
        .to_string();
    assert!(
        e.contains("controller.horizon") && e.contains("GiB") && e.contains("at most 4"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
