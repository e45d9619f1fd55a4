//! One conformance suite run on every `Plant` (rapier, analytic, and the paper
//! plants where the property means something): agreement of the two robot
//! plants, energy conservation, the gravity torque of a payload, momentum
//! change by an impulse, bit-identical reruns.

use std::path::{Path, PathBuf};

use feasible_model::{DynamicsWorkspace, Parameters, Robot};
use feasible_plant::spec::{
    DecayingDisturbance, DisturbanceSpec, Envelope, PulseDisturbance, RandomDisturbance,
    ScheduleSpec,
};
use feasible_plant::{AnalyticPlant, PaperModel, PaperPlant, Plant, PlantConfig, RapierPlant};
use nalgebra::DMatrix;

fn robots_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots")
}

fn load(name: &str) -> Robot {
    let path = robots_dir().join(name);
    Robot::from_urdf_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

type Factory = fn(&Robot, &PlantConfig, &[f64], &[f64]) -> Box<dyn Plant>;

fn rapier(robot: &Robot, c: &PlantConfig, q0: &[f64], qd0: &[f64]) -> Box<dyn Plant> {
    Box::new(RapierPlant::new(robot, c, q0, qd0).expect("rapier plant"))
}

fn analytic(robot: &Robot, c: &PlantConfig, q0: &[f64], qd0: &[f64]) -> Box<dyn Plant> {
    Box::new(AnalyticPlant::new(robot, c, q0, qd0).expect("analytic plant"))
}

const ROBOT_PLANTS: [(&str, Factory); 2] = [("rapier", rapier), ("analytic", analytic)];

/// Schedules that set every moving joint's damping and friction to zero.
fn lossless(robot: &Robot) -> Vec<ScheduleSpec> {
    let mut s = Vec::new();
    for j in robot.joints() {
        if j.kind.is_moving() && j.locked.is_none() {
            for kind in ["damping", "friction"] {
                let profile = Envelope::Constant { value: 1.0 };
                s.push(if kind == "damping" {
                    ScheduleSpec::Damping {
                        joint: j.name.clone(),
                        value: 0.0,
                        profile,
                    }
                } else {
                    ScheduleSpec::Friction {
                        joint: j.name.clone(),
                        value: 0.0,
                        profile,
                    }
                });
            }
        }
    }
    s
}

fn gravity(robot: &Robot, params: &Parameters, q: &[f64]) -> Vec<f64> {
    let mut ws = DynamicsWorkspace::new(robot);
    let mut g = vec![0.0; robot.dof()];
    robot
        .gravity_torque(params, q, &mut ws, &mut g)
        .expect("gravity");
    g
}

fn mass_matrix(robot: &Robot, params: &Parameters, q: &[f64]) -> DMatrix<f64> {
    let mut ws = DynamicsWorkspace::new(robot);
    let n = robot.dof();
    let mut m = DMatrix::zeros(n, n);
    robot
        .mass_matrix(params, q, &mut ws, &mut m)
        .expect("mass matrix");
    m
}

#[test]
fn rapier_and_analytic_agree_on_arm7() {
    // The agreement required of the two plants: state error below 1e-3 over 2 s at 1 kHz.
    //
    // The torque sequence is recorded from a PD + gravity-compensation loop
    // closed around the analytic plant, tracking q0 + A (1 - cos w t), then
    // replayed open loop on both plants (the analytic replay reproduces the
    // recording bit for bit). The posture hangs: the gravity stiffness dg/dq is
    // positive semidefinite there (checked below), so open-loop integration
    // differences are not amplified exponentially as about an upright pose.
    let robot = load("arm7.urdf");
    let n = robot.dof();
    let q0 = vec![0.0, -1.7, 0.0, 0.0, 0.0, -1.5, 0.0, 0.02];
    let nominal = robot.nominal_parameters();
    let mut ws = DynamicsWorkspace::new(&robot);
    {
        let mut k = DMatrix::zeros(n, n);
        robot
            .gravity_jacobian(&nominal, &q0, &mut ws, &mut k)
            .expect("gravity stiffness");
        let min = ((&k + k.transpose()) * 0.5)
            .symmetric_eigenvalues()
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(min > -1e-9, "posture is not gravity-stable: {min}");
    }
    let qd0 = vec![0.0; n];
    let m0 = mass_matrix(&robot, &nominal, &q0);
    let period = 1e-3;
    let steps = 2000;
    let analytic_cfg = PlantConfig {
        step_s: 1e-4,
        ..PlantConfig::default()
    };
    let rapier_cfg = PlantConfig::default();
    // Record.
    let mut rec = AnalyticPlant::new(&robot, &analytic_cfg, &q0, &qd0).expect("analytic");
    let (wc, amp_rev, amp_pri) = (12.0, 0.1, 0.005);
    let mut torques = Vec::with_capacity(steps);
    let mut g = vec![0.0; n];
    let mut e = vec![0.0; n];
    for k in 0..steps {
        let t = k as f64 * period;
        let x = rec.state().to_vec();
        let (q, qd) = x.split_at(n);
        robot
            .gravity_torque(&nominal, q, &mut ws, &mut g)
            .expect("g");
        for i in 0..n {
            let w = std::f64::consts::TAU * (0.4 + 0.09 * i as f64);
            let a = if robot.is_revolute(i) {
                amp_rev
            } else {
                amp_pri
            };
            let q_ref = q0[i] + a * (1.0 - (w * t).cos());
            let qd_ref = a * w * (w * t).sin();
            e[i] = wc * wc * (q_ref - q[i]) + 2.0 * wc * (qd_ref - qd[i]);
        }
        let u: Vec<f64> = (0..n)
            .map(|i| g[i] + (0..n).map(|j| m0[(i, j)] * e[j]).sum::<f64>())
            .collect();
        rec.advance(&u, period).expect("record step");
        torques.push(u);
    }
    // Replay.
    let mut a = AnalyticPlant::new(&robot, &analytic_cfg, &q0, &qd0).expect("analytic");
    let mut r = RapierPlant::new(&robot, &rapier_cfg, &q0, &qd0).expect("rapier");
    let mut max_err: f64 = 0.0;
    let mut max_excursion: f64 = 0.0;
    for (k, u) in torques.iter().enumerate() {
        a.advance(u, period).expect("analytic step");
        r.advance(u, period).expect("rapier step");
        for (i, (xa, xr)) in a.state().iter().zip(r.state()).enumerate() {
            max_err = max_err.max((xa - xr).abs());
            if i < n {
                max_excursion = max_excursion.max((xa - q0[i]).abs());
            }
        }
        if k % 500 == 499 {
            println!(
                "t = {:.1} s: max |x_rapier - x_analytic| so far {max_err:.3e}",
                (k + 1) as f64 * period
            );
        }
    }
    assert_eq!(
        a.state(),
        rec.state(),
        "the analytic replay reproduces the recording"
    );
    println!(
        "arm7 rapier vs analytic, 2 s at 1 kHz (both plants at their default 100 us step; rapier semi-implicit Euler, analytic RK4): \
         max |x_rapier - x_analytic| = {max_err:.3e} (largest joint excursion {max_excursion:.3} rad)"
    );
    assert!(
        max_excursion > 0.2,
        "the test must move the arm: {max_excursion}"
    );
    assert!(max_err < 1e-3, "state error {max_err}");
}

/// `(kinetic + potential)` energy of a robot state under `params`.
fn energy(robot: &Robot, params: &Parameters, x: &[f64]) -> f64 {
    let n = robot.dof();
    let mut ws = DynamicsWorkspace::new(robot);
    let (q, qd) = x.split_at(n);
    robot
        .kinetic_energy(params, q, qd, &mut ws)
        .expect("kinetic")
        + robot
            .potential_energy(params, q, &mut ws)
            .expect("potential")
}

fn lossless_params(robot: &Robot) -> Parameters {
    let mut p = robot.nominal_parameters();
    p.clear_damping_and_friction();
    p
}

/// Unforced, undamped swing of planar2 from rest, 1 s at 1 kHz: returns the
/// largest energy deviation relative to the largest kinetic energy of the swing.
fn energy_drift(make: Factory) -> f64 {
    let robot = load("planar2.urdf");
    let config = PlantConfig {
        schedules: lossless(&robot),
        ..PlantConfig::default()
    };
    let params = lossless_params(&robot);
    // 0.37 rad and 0.3 rad from the hanging pose: a swing well inside the limits.
    let q0 = [-1.2, 0.3];
    let mut plant = make(&robot, &config, &q0, &[0.0, 0.0]);
    let e0 = energy(&robot, &params, plant.state());
    let mut ws = DynamicsWorkspace::new(&robot);
    let (mut de, mut ke_max) = (0.0f64, 0.0f64);
    for _ in 0..1000 {
        plant.advance(&[0.0, 0.0], 1e-3).expect("step");
        let x = plant.state();
        de = de.max((energy(&robot, &params, x) - e0).abs());
        ke_max = ke_max.max(
            robot
                .kinetic_energy(&params, &x[..2], &x[2..], &mut ws)
                .expect("ke"),
        );
    }
    assert!(ke_max > 0.5, "the arm must swing: KE max {ke_max} J");
    de / ke_max
}

#[test]
fn unforced_undamped_swing_conserves_energy() {
    // Tolerances: RK4 at h = 100 us has a local energy error O(h^5) per step;
    // over 1 s that stays far below 1e-6 of the swing's kinetic energy.
    // rapier's semi-implicit (symplectic) Euler has a bounded O(h) energy
    // oscillation without drift: for a pendulum of frequency w the relative
    // amplitude is about w h / 2 (here w ~ 5 rad/s, h = 1e-4: ~3e-4); we allow 2e-3.
    for (name, make) in ROBOT_PLANTS {
        let drift = energy_drift(make);
        let tol = if name == "analytic" { 1e-6 } else { 2e-3 };
        println!(
            "{name}: max |E(t) - E(0)| / KE_max over a 1 s swing = {drift:.3e} (tolerance {tol:.0e})"
        );
        assert!(drift < tol, "{name}: energy drift {drift}");
    }
}

#[test]
fn payload_step_changes_gravity_torque_by_m_g_l() {
    // planar2 stretched along +x (q = 0): a payload of m = 1.5 kg at the end of
    // the forearm (0.4 m past the elbow, 0.9 m past the shoulder) adds
    // m g 0.9 to the shoulder's and m g 0.4 to the elbow's holding torque.
    let robot = load("planar2.urdf");
    let (m, g) = (1.5, 9.81);
    let expected = [m * g * 0.9, m * g * 0.4];
    let q0 = [0.0, 0.0];
    let nominal = robot.nominal_parameters();
    let g_nominal = gravity(&robot, &nominal, &q0);
    for (name, make) in ROBOT_PLANTS {
        let config = PlantConfig {
            schedules: vec![ScheduleSpec::Payload {
                link: "fore_link".into(),
                mass_kg: m,
                com_m: [0.4, 0.0, 0.0],
                inertia: [0.0; 6],
                profile: Envelope::Step {
                    at_s: 0.0,
                    from: 0.0,
                    to: 1.0,
                },
            }],
            ..PlantConfig::default()
        };
        let mut plant = make(&robot, &config, &q0, &[0.0, 0.0]);
        // Hold with the nominal gravity torque for T = 1 ms; the missing holding
        // torque shows as the momentum change: delta_g = -M(q) qd(T) / T.
        let period = 1e-3;
        plant.advance(&g_nominal, period).expect("step");
        let mut with_payload = nominal.clone();
        with_payload
            .set_payload(&robot, "fore_link", m, [0.4, 0.0, 0.0], [[0.0; 3]; 3])
            .expect("payload");
        let x = plant.state();
        let mm = mass_matrix(&robot, &with_payload, &x[..2]);
        for i in 0..2 {
            let p: f64 = (0..2).map(|j| mm[(i, j)] * x[2 + j]).sum();
            let measured = -p / period;
            println!(
                "{name}: joint {i} gravity torque change {measured:.5} N m, m g l = {:.5}",
                expected[i]
            );
            // First order in T: the arm moves by ~qdd T^2 / 2 in the window (3e-4 relative).
            assert!(
                (measured - expected[i]).abs() < 2e-3 * expected[i],
                "{name} joint {i}: {measured} vs {}",
                expected[i]
            );
        }
        let names = plant.parameter_names();
        let mass = names
            .iter()
            .position(|n| n.ends_with("mass_kg"))
            .and_then(|i| plant.parameter_values().get(i).copied());
        assert_eq!(mass, Some(m), "{name} reports the payload mass: {names:?}");
    }
}

fn pulse_on(
    joint: Option<&str>,
    link: Option<&str>,
    impulse: f64,
    start: f64,
    dur: f64,
) -> DisturbanceSpec {
    DisturbanceSpec::Pulse(PulseDisturbance {
        joint: joint.map(str::to_string),
        link: link.map(str::to_string),
        force: link.map(|_| [0.0, 0.0, 1.0]),
        torque: None,
        point: link.map(|_| [0.4, 0.0, 0.0]),
        bound: impulse / dur,
        start_s: start,
        duration_s: dur,
        impulse,
    })
}

#[test]
fn known_impulse_changes_momentum_by_that_impulse() {
    // Zero gravity, no damping, from rest: the generalized momentum M(q) qd
    // at the end of a short push equals the push's joint-space impulse, up to
    // the velocity-squared term (1/2) qd' (dM/dq) qd integrated over the push
    // (2.65 ms, J = 0.02: about 2e-4 of J).
    const J: f64 = 0.02;
    let robot = load("planar2.urdf");
    let params = {
        let mut p = lossless_params(&robot);
        p.set_gravity([0.0; 3]).expect("gravity");
        p
    };
    let q0 = [0.3, -0.4];
    // Joint pulse of J N m s on the elbow, starting mid-step (the plant
    // applies each substep's exact mean, so the impulse is delivered exactly)
    // and ending at 13 ms; link pulse of J N s along +z at the forearm's end, whose joint-space
    // impulse is J^T F: (x_end - x_joint) * F_z for each joint axis -y.
    let cases: [(&str, DisturbanceSpec); 2] = [
        ("joint", pulse_on(Some("elbow"), None, J, 0.01035, 0.00265)),
        (
            "link",
            pulse_on(None, Some("fore_link"), J, 0.01035, 0.00265),
        ),
    ];
    for (name, make) in ROBOT_PLANTS {
        for (case, d) in &cases {
            let config = PlantConfig {
                gravity: [0.0; 3],
                schedules: lossless(&robot),
                disturbances: vec![d.clone()],
                ..PlantConfig::default()
            };
            let mut plant = make(&robot, &config, &q0, &[0.0, 0.0]);
            let mut reported = [0.0; 2];
            for _ in 0..13 {
                plant.advance(&[0.0, 0.0], 1e-3).expect("step");
                for (r, a) in reported.iter_mut().zip(plant.applied_disturbance()) {
                    *r += a * 1e-3;
                }
            }
            let x = plant.state();
            let mm = mass_matrix(&robot, &params, &x[..2]);
            let p: Vec<f64> = (0..2)
                .map(|i| (0..2).map(|j| mm[(i, j)] * x[2 + j]).sum())
                .collect();
            let expected = if *case == "joint" {
                [0.0, J]
            } else {
                // Forearm end at q0 (x measured along the arm from each axis).
                let (c1, c12) = (q0[0].cos(), (q0[0] + q0[1]).cos());
                [J * (0.5 * c1 + 0.4 * c12), J * 0.4 * c12]
            };
            println!(
                "{name}/{case}: momentum {p:.7?}, reported impulse {reported:.7?}, expected {expected:.7?}"
            );
            for i in 0..2 {
                assert!(
                    (p[i] - expected[i]).abs() < 1e-3 * J,
                    "{name}/{case} momentum {p:?} vs {expected:?}"
                );
                // The reported disturbance is J^T F at the substep's start configuration.
                assert!(
                    (reported[i] - expected[i]).abs() < 1e-3 * J,
                    "{name}/{case} reported {reported:?} vs {expected:?}"
                );
            }
        }
    }
}

fn busy_config() -> PlantConfig {
    PlantConfig {
        disturbances: vec![
            DisturbanceSpec::Random(RandomDisturbance {
                joint: Some("joint2".into()),
                link: None,
                force: None,
                torque: None,
                point: None,
                bound: 2.0,
                amplitude: 2.0,
                seed: 42,
                sample_period_s: 0.002,
                bandwidth_hz: Some(20.0),
                end_s: None,
            }),
            pulse_on(None, Some("hand"), 0.2, 0.05, 0.01),
        ],
        schedules: vec![ScheduleSpec::Payload {
            link: "hand".into(),
            mass_kg: 1.0,
            com_m: [0.0, 0.0, 0.05],
            inertia: [1e-3, 1e-3, 1e-3, 0.0, 0.0, 0.0],
            profile: Envelope::Ramp {
                start_s: 0.02,
                end_s: 0.08,
                from: 0.0,
                to: 1.0,
            },
        }],
        ..PlantConfig::default()
    }
}

fn run_bits(plant: &mut dyn Plant, u: &[f64], steps: usize) -> Vec<u64> {
    let mut bits = Vec::new();
    for _ in 0..steps {
        plant.advance(u, 1e-3).expect("step");
        bits.extend(plant.state().iter().map(|v| v.to_bits()));
        bits.extend(plant.applied_disturbance().iter().map(|v| v.to_bits()));
        bits.extend(plant.parameter_values().iter().map(|v| v.to_bits()));
    }
    bits
}

#[test]
fn identical_runs_are_bit_identical() {
    let robot = load("arm7.urdf");
    let q0 = vec![0.0, -1.7, 0.0, 0.0, 0.0, -1.5, 0.0, 0.02];
    let qd0 = vec![0.0; robot.dof()];
    let u = gravity(&robot, &robot.nominal_parameters(), &q0);
    let config = busy_config();
    for (name, make) in ROBOT_PLANTS {
        let mut a = make(&robot, &config, &q0, &qd0);
        let mut b = make(&robot, &config, &q0, &qd0);
        let ra = run_bits(a.as_mut(), &u, 100);
        let rb = run_bits(b.as_mut(), &u, 100);
        assert!(ra == rb, "{name}: two fresh runs differ");
        let mut x0 = q0.clone();
        x0.extend_from_slice(&qd0);
        a.reset(&x0).expect("reset");
        let rc = run_bits(a.as_mut(), &u, 100);
        let same_after_reset = ra == rc;
        println!(
            "{name}: fresh runs bit-identical; rerun after reset() identical: {same_after_reset}"
        );
        assert!(same_after_reset, "{name}: a run after reset() differs");
    }
    // The paper plants.
    let d = vec![DisturbanceSpec::Decaying(DecayingDisturbance {
        joint: Some("0".into()),
        link: None,
        force: None,
        torque: None,
        point: None,
        bound: 1.0,
        scale: 1.0,
    })];
    let mut a = PaperPlant::new(PaperModel::Example2, &[3.0], &d, Path::new(".")).expect("plant");
    let mut b = PaperPlant::new(PaperModel::Example2, &[3.0], &d, Path::new(".")).expect("plant");
    assert!(run_bits(&mut a, &[-1.0], 5) == run_bits(&mut b, &[-1.0], 5));
}

#[test]
fn non_finite_input_is_an_error_and_leaves_the_state() {
    let robot = load("planar2.urdf");
    for (name, make) in ROBOT_PLANTS {
        let mut plant = make(&robot, &PlantConfig::default(), &[0.1, 0.2], &[0.0, 0.0]);
        let before = plant.state().to_vec();
        let err = plant
            .advance(&[f64::NAN, 0.0], 1e-3)
            .expect_err("NaN rejected");
        assert!(err.to_string().contains("u[0]"), "{name}: {err}");
        assert!(plant.advance(&[0.0], 1e-3).is_err(), "{name}: wrong length");
        assert!(
            plant.advance(&[0.0, 0.0], 0.0).is_err(),
            "{name}: zero period"
        );
        assert_eq!(plant.state(), &before[..], "{name}");
        assert_eq!(plant.step_index(), 0);
    }
    let mut p = PaperPlant::new(PaperModel::Example2, &[3.0], &[], Path::new(".")).expect("plant");
    assert!(p.advance(&[f64::INFINITY], 1.0).is_err());
    assert_eq!(p.state(), &[3.0]);
}

#[test]
fn payload_picked_up_in_motion_conserves_momentum_and_plants_agree() {
    // The paper's model carries (dB/dt) qd: across a step of alpha the
    // generalized momentum B(q, alpha) qd is continuous (an inelastic capture).
    let robot = load("planar2.urdf");
    let (m, at) = (1.0, 0.0305);
    let config = PlantConfig {
        schedules: vec![ScheduleSpec::Payload {
            link: "fore_link".into(),
            mass_kg: m,
            com_m: [0.4, 0.0, 0.0],
            inertia: [0.0; 6],
            profile: Envelope::Step {
                at_s: at,
                from: 0.0,
                to: 1.0,
            },
        }],
        ..PlantConfig::default()
    };
    let nominal = robot.nominal_parameters();
    let mut loaded = nominal.clone();
    loaded
        .set_payload(&robot, "fore_link", m, [0.4, 0.0, 0.0], [[0.0; 3]; 3])
        .expect("payload");
    let q0 = [-1.0, 0.5];
    let qd0 = [1.5, -1.0];
    let mut states = Vec::new();
    for (name, make) in ROBOT_PLANTS {
        let mut plant = make(&robot, &config, &q0, &qd0);
        let u = [0.0, 0.0];
        let mut before = Vec::new();
        for k in 0..60 {
            if k == 30 {
                before = plant.state().to_vec();
            }
            plant.advance(&u, 1e-3).expect("step");
            if k == 30 {
                // The period [30, 31) ms contains the pick-up at 30.5 ms:
                // momentum just before it (nominal M) vs just after (loaded M),
                // up to the 1 ms of unloaded/loaded motion around it.
                let after = plant.state();
                let p_before: Vec<f64> = {
                    let mm = mass_matrix(&robot, &nominal, &before[..2]);
                    (0..2)
                        .map(|i| (0..2).map(|j| mm[(i, j)] * before[2 + j]).sum())
                        .collect()
                };
                let p_after: Vec<f64> = {
                    let mm = mass_matrix(&robot, &loaded, &after[..2]);
                    (0..2)
                        .map(|i| (0..2).map(|j| mm[(i, j)] * after[2 + j]).sum())
                        .collect()
                };
                // Had the plant kept the velocity, the momentum would have jumped
                // by (M_loaded - M_nominal) qd; the 1 ms window around the step adds
                // only gravity's and Coriolis' impulse (a few percent of that).
                let dm = mass_matrix(&robot, &loaded, &before[..2])
                    - mass_matrix(&robot, &nominal, &before[..2]);
                let jump: f64 = (0..2)
                    .map(|i| {
                        (0..2)
                            .map(|j| dm[(i, j)] * before[2 + j])
                            .sum::<f64>()
                            .powi(2)
                    })
                    .sum::<f64>()
                    .sqrt();
                let change: f64 = (0..2)
                    .map(|i| (p_after[i] - p_before[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                println!(
                    "{name}: momentum before pick-up {p_before:.4?}, after {p_after:.4?} (|change| {change:.4} vs {jump:.4} had qd been kept); shoulder speed {:.4} -> {:.4}",
                    before[2], after[2]
                );
                assert!(
                    change < 0.1 * jump,
                    "{name}: momentum not continuous: {change} vs {jump}"
                );
            }
        }
        states.push(plant.state().to_vec());
    }
    let err = states[0]
        .iter()
        .zip(&states[1])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    println!("rapier vs analytic 30 ms after the pick-up: max state difference {err:.3e}");
    assert!(err < 1e-3, "{err}");
}

#[test]
fn rapier_link_poses_match_the_model_kinematics() {
    // Frames (URDF origins, axes, fixed joints) and the mimic finger: rapier's
    // bodies vs the model's forward kinematics at rapier's own coordinates.
    let robot = load("arm7.urdf");
    let n = robot.dof();
    let q0 = vec![0.3, -1.0, 0.5, 0.8, -0.4, 0.6, 0.2, 0.015];
    let mut plant =
        RapierPlant::new(&robot, &PlantConfig::default(), &q0, &vec![0.0; n]).expect("rapier");
    let g = gravity(&robot, &robot.nominal_parameters(), &q0);
    // Move the fingers (the follower is driven only through rapier's coupling).
    let finger = robot.dof_index("finger_left").expect("finger_left");
    let mut u = g.clone();
    for k in 0..100 {
        u[finger] = g[finger] + 0.5 * (k as f64 * 0.06).sin();
        plant.advance(&u, 1e-3).expect("step");
    }
    let q = plant.state()[..n].to_vec();
    assert!(
        (q[finger] - q0[finger]).abs() > 1e-3,
        "fingers moved: {}",
        q[finger]
    );
    let mut ws = DynamicsWorkspace::new(&robot);
    let mut poses = vec![nalgebra::Isometry3::identity(); robot.links().len()];
    robot.world_from_links(&q, &mut ws, &mut poses).expect("fk");
    let mut worst: f64 = 0.0;
    for (l, link) in robot.links().iter().enumerate() {
        let r = plant.world_from_link(l).expect("body");
        let dp = (r.translation.vector - poses[l].translation.vector).norm();
        let dr = r.rotation.angle_to(&poses[l].rotation);
        assert!(
            dp < 1e-6 && dr < 1e-6,
            "link {}: {dp} m, {dr} rad",
            link.name
        );
        worst = worst.max(dp).max(dr);
    }
    println!("rapier vs model link poses on arm7 (incl. the mimic finger): worst {worst:.2e}");
}

#[test]
fn joint_limits_are_physical_stops() {
    // planar2's elbow is limited to [-2.8, 2.8] rad; a constant 5 N m drives it
    // into the upper stop in zero gravity. The stop must hold it there.
    let robot = load("planar2.urdf");
    for (name, make) in ROBOT_PLANTS {
        let config = PlantConfig {
            gravity: [0.0; 3],
            ..PlantConfig::default()
        };
        let mut plant = make(&robot, &config, &[0.0, 2.0], &[0.0, 0.0]);
        let mut q_max: f64 = 0.0;
        for _ in 0..500 {
            plant.advance(&[0.0, 5.0], 1e-3).expect("step");
            q_max = q_max.max(plant.state()[1]);
        }
        let (q, qd) = (plant.state()[1], plant.state()[3]);
        println!(
            "{name}: elbow pushed into its 2.8 rad stop: max q {q_max:.5}, final q {q:.5}, qd {qd:.2e}"
        );
        // rapier's constraint stabilisation lets it sink a little into the stop.
        assert!(q_max < 2.8 + 5e-3, "{name}: {q_max}");
        assert!(
            (q - 2.8).abs() < 5e-3 && qd.abs() < 1e-2,
            "{name}: q {q} qd {qd}"
        );
    }
}

#[test]
fn scheduled_friction_holds_a_joint_below_its_breakaway_torque() {
    // Zero gravity, elbow friction scheduled to 2 N m: a 1 N m torque cannot
    // move it (both plants apply dry friction: rapier as a constraint, the
    // analytic plant as a bounded impulse); the same torque with the nominal
    // zero friction accelerates it; 3 N m slides it against 2 N m of friction,
    // the same way in both plants.
    let robot = load("planar2.urdf");
    let mut sliding: Vec<Vec<f64>> = Vec::new();
    for (name, make) in ROBOT_PLANTS {
        let friction = |value: f64| PlantConfig {
            gravity: [0.0; 3],
            schedules: vec![ScheduleSpec::Friction {
                joint: "elbow".into(),
                value,
                profile: Envelope::Constant { value: 1.0 },
            }],
            ..PlantConfig::default()
        };
        let mut held = make(&robot, &friction(2.0), &[0.0, 0.5], &[0.0, 0.0]);
        let mut free = make(&robot, &friction(0.0), &[0.0, 0.5], &[0.0, 0.0]);
        for _ in 0..200 {
            held.advance(&[0.0, 1.0], 1e-3).expect("step");
            free.advance(&[0.0, 1.0], 1e-3).expect("step");
        }
        let mut slide = make(&robot, &friction(2.0), &[0.0, 0.5], &[0.0, 0.0]);
        for _ in 0..200 {
            slide.advance(&[0.0, 3.0], 1e-3).expect("step");
        }
        sliding.push(slide.state().to_vec());
        let (qd_held, qd_free) = (held.state()[3], free.state()[3]);
        println!(
            "{name}: elbow speed after 0.2 s at 1 N m: friction 2 N m {qd_held:.2e}, none {qd_free:.3}; at 3 N m against 2 N m: {:.4}",
            slide.state()[3]
        );
        assert!(qd_held.abs() < 6e-3, "{name}: {qd_held}");
        assert!(qd_free > 0.5, "{name}: {qd_free}");
        let names = held.parameter_names();
        let i = names
            .iter()
            .position(|n| n == "friction.elbow")
            .expect("reported");
        assert_eq!(held.parameter_values()[i], 2.0);
    }
    let diff = sliding[0]
        .iter()
        .zip(&sliding[1])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        diff < 1e-3,
        "sliding friction differs between the plants by {diff}"
    );
}
