//! The six paper scenario files load and carry the paper's settings
//! (Scokaert, Mayne, Rawlings, Section V).

use std::path::{Path, PathBuf};

use feasible_scenario::{
    Algorithm, Constraints, LocalLaw, ModelSpec, PaperModelName, PlantKind, Scenario, load,
};
use feasible_vocab::TerminalKind;

fn paper(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/paper")
        .join(format!("{name}.toml"))
}

fn load_ok(name: &str) -> Scenario {
    match load(paper(name)) {
        Ok(s) => s,
        Err(e) => panic!("{name}: {e}"),
    }
}

fn bounds(s: &Scenario) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    match &s.controller.constraints {
        Constraints::Box(b) => (
            b.x_min.iter().copied().collect(),
            b.x_max.iter().copied().collect(),
            b.u_min.iter().copied().collect(),
            b.u_max.iter().copied().collect(),
        ),
        Constraints::Joint(_) => panic!("{}: expected box constraints", s.name),
    }
}

#[test]
fn exactly_the_six_paper_files_exist() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".toml"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    assert_eq!(
        names,
        [
            "example1-classical-optimal.toml",
            "example1-classical-suboptimal.toml",
            "example1-dual-optimal.toml",
            "example1-dual-suboptimal.toml",
            "example2-disturbance.toml",
            "example2-mismatch.toml",
        ]
    );
}

#[test]
fn example1_files_have_the_papers_settings() {
    let cases = [
        ("example1-classical-optimal", Algorithm::OptimalClassical),
        (
            "example1-classical-suboptimal",
            Algorithm::SuboptimalClassical,
        ),
        ("example1-dual-optimal", Algorithm::OptimalDual),
        ("example1-dual-suboptimal", Algorithm::SuboptimalDual),
    ];
    for (name, algorithm) in cases {
        let s = load_ok(name);
        assert_eq!(s.name, name);
        assert_eq!(s.controller.algorithm, algorithm, "{name}");
        let ModelSpec::Linear(m) = &s.model else {
            panic!("{name}: linear model expected");
        };
        // Paper eq. (18): A = [[2, -0.96], [1, 0]], B = [1, 0]'.
        assert_eq!(
            m.a.as_slice(),
            &[2.0, 1.0, -0.96, 0.0],
            "{name}: A (column-major)"
        );
        assert_eq!(m.b.as_slice(), &[1.0, 0.0], "{name}: B");
        assert_eq!(m.x0.as_slice(), &[1.0, 1.0], "{name}: x0");
        assert_eq!(s.controller.horizon, 5);
        assert_eq!(s.controller.dt, 1.0);
        // L(x, u) = x'x + u'u: Q = I, R = 1.
        assert_eq!(s.controller.q, nalgebra::DMatrix::identity(2, 2));
        assert_eq!(s.controller.r.as_slice(), &[1.0]);
        let (x_min, x_max, u_min, u_max) = bounds(&s);
        assert_eq!((x_min, x_max), (vec![-1.0, -1.0], vec![1.0, 1.0]));
        assert_eq!((u_min, u_max), (vec![-0.5], vec![0.5]));
        assert_eq!(s.plant.kind, PlantKind::Linear);
        assert!(s.plant.linear.is_none(), "{name}: nominal plant");
        assert!(s.plant.disturbance.is_empty());
        assert_eq!(s.steps, 20);
        if algorithm.is_dual() {
            // W = {||x||_inf <= 0.225}, h_L = LQR; x_3 in W.
            assert_eq!(
                s.controller.terminal.set,
                TerminalKind::Box(vec![0.225, 0.225])
            );
            assert_eq!(s.controller.terminal.local_law, LocalLaw::Lqr);
            assert_eq!(s.expect.enters_terminal_set_within_s, Some(3.0));
        } else {
            assert_eq!(s.controller.terminal.set, TerminalKind::Origin);
        }
    }
}

#[test]
fn example2_files_have_the_papers_settings() {
    for name in ["example2-disturbance", "example2-mismatch"] {
        let s = load_ok(name);
        let ModelSpec::Paper(m) = &s.model else {
            panic!("{name}: paper model expected");
        };
        assert_eq!(m.name, PaperModelName::Example2);
        assert_eq!(s.controller.algorithm, Algorithm::SuboptimalDual);
        assert_eq!(s.controller.horizon, 2);
        assert_eq!(s.controller.mu, 0.1);
        let (x_min, x_max, u_min, u_max) = bounds(&s);
        assert_eq!((x_min, x_max), (vec![-2.5], vec![2.5]));
        assert_eq!((u_min, u_max), (vec![-2.0], vec![2.0]));
        assert_eq!(s.controller.terminal.set, TerminalKind::Box(vec![0.5]));
        assert_eq!(s.controller.terminal.local_law, LocalLaw::Zero);
        assert_eq!(s.plant.disturbance.len(), 1);
    }
    let d = load_ok("example2-disturbance");
    assert_eq!(d.model.initial_state().as_slice(), &[3.0]);
    assert!(d.starts_outside_constraints, "x0 = 3 > 2.5");
    assert_eq!(d.plant.kind, PlantKind::Example2);
    let m = load_ok("example2-mismatch");
    assert_eq!(m.plant.kind, PlantKind::Example2Mismatch);
    assert_eq!(m.expect.fails_at_s, vec![10.0]);
}
