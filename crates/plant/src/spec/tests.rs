//! Parsing and validation tests for the spec types.

use std::path::Path;

use super::*;

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Doc {
    plant: PerturbationSpec,
}

struct Nominal;

impl NominalParameters for Nominal {
    fn link_names(&self) -> Vec<String> {
        vec!["upper".into(), "hand".into()]
    }
    fn link_inertial(&self, link: &str) -> Option<(f64, [f64; 3], [f64; 6])> {
        match link {
            "upper" => Some((2.0, [0.0, 0.0, 0.2], [0.01, 0.01, 0.002, 0.0, 0.0, 0.0])),
            "hand" => Some((1.0, [0.0, 0.0, 0.0], [0.001, 0.001, 0.001, 0.0, 0.0, 0.0])),
            _ => None,
        }
    }
    fn joint_dynamics(&self, joint: &str) -> Option<(f64, f64)> {
        (joint == "elbow").then_some((0.1, 0.0))
    }
}

const EXAMPLE: &str = r#"
[plant]
theta_m = 2.0

[[plant.disturbance]]
kind = "pulse"
joint = "elbow"
start_s = 1.0
duration_s = 0.05
impulse = 1.0
bound = 20.0

[[plant.disturbance]]
kind = "random"
joint = "elbow"
amplitude = 0.5
seed = 7
sample_period_s = 0.001
bandwidth_hz = 20.0
bound = 0.5

[[plant.disturbance]]
kind = "sinusoid"
link = "hand"
force = [0.0, 1.0, 0.0]
amplitude = 2.0
frequency_hz = 1.5
bound = 2.0

[[plant.disturbance]]
kind = "decaying"
joint = "0"
bound = 1.0

[[plant.schedule]]
kind = "payload"
link = "hand"
mass_kg = 1.5
com_m = [0.0, 0.0, 0.05]
inertia = [1e-3, 1e-3, 1e-3, 0.0, 0.0, 0.0]
profile = { kind = "step", at_s = 2.0 }

[[plant.schedule]]
kind = "damping"
joint = "elbow"
value = 0.3
profile = { kind = "ramp", start_s = 0.0, end_s = 1.0 }
"#;

#[test]
fn example_parses_and_validates() {
    let doc: Doc = toml::from_str(EXAMPLE).expect("example parses");
    assert_eq!(doc.plant.disturbance.len(), 4);
    assert_eq!(doc.plant.schedule.len(), 2);
    let peak = doc
        .plant
        .validate(5.0, &Nominal)
        .expect("example validates");
    // Independent: after 2 s, theta = payload (1.5, 0, 0, 0.075, I_o) and damping 0.2.
    // I_o xx = yy = 1e-3 + 1.5 * 0.05^2 = 0.00475, zz = 1e-3.
    let expected = (1.5f64.powi(2)
        + 0.075f64.powi(2)
        + 2.0 * 0.00475f64.powi(2)
        + 1e-3f64.powi(2)
        + 0.2f64.powi(2))
    .sqrt();
    assert!((peak - expected).abs() < 1e-12, "{peak} vs {expected}");
}

#[test]
fn unknown_field_is_rejected_with_its_name() {
    let text = EXAMPLE.replace("impulse = 1.0", "impulse = 1.0\nimpluse = 2.0");
    let err = toml::from_str::<Doc>(&text).expect_err("typo rejected");
    assert!(err.to_string().contains("impluse"), "{err}");
}

#[test]
fn unknown_kind_is_rejected() {
    let text = EXAMPLE.replace("kind = \"pulse\"", "kind = \"push\"");
    let err = toml::from_str::<Doc>(&text).expect_err("kind rejected");
    assert!(err.to_string().contains("push"), "{err}");
}

#[test]
fn bound_below_pulse_peak_is_rejected() {
    let text = EXAMPLE.replace("bound = 20.0", "bound = 10.0");
    let doc: Doc = toml::from_str(&text).expect("parses");
    let err = doc
        .plant
        .validate(5.0, &Nominal)
        .expect_err("bound too small");
    let msg = err.to_string();
    assert!(msg.contains("plant.disturbance[0].bound"), "{msg}");
}

#[test]
fn schedule_leaving_its_ball_is_rejected() {
    let text = EXAMPLE.replace("theta_m = 2.0", "theta_m = 1.0");
    let doc: Doc = toml::from_str(&text).expect("parses");
    let err = doc
        .plant
        .validate(5.0, &Nominal)
        .expect_err("leaves the ball");
    let msg = err.to_string();
    assert!(msg.contains("plant.theta_m"), "{msg}");
    assert!(msg.contains("t = 2.0"), "{msg}");
    // Before the pick-up the run stays inside: only the damping ramp (0.2).
    let doc: Doc = toml::from_str(&text).expect("parses");
    assert!(doc.plant.validate(1.9, &Nominal).is_ok());
}

#[test]
fn mass_scale_all_links_measures_every_link() {
    let s = [ScheduleSpec::MassScale {
        link: "*".into(),
        scale: 1.2,
        profile: Envelope::Constant { value: 1.0 },
    }];
    let (peak, _) = peak_deviation(&s, 1.0, &Nominal).expect("ok");
    let a = standard_parameters(2.0, [0.0, 0.0, 0.2], [0.01, 0.01, 0.002, 0.0, 0.0, 0.0]);
    let b = standard_parameters(1.0, [0.0; 3], [0.001, 0.001, 0.001, 0.0, 0.0, 0.0]);
    let expected = 0.2 * a.iter().chain(b.iter()).map(|v| v * v).sum::<f64>().sqrt();
    assert!((peak - expected).abs() < 1e-12);
}

#[test]
fn unknown_link_and_bad_inertia_name_the_field() {
    let s = [ScheduleSpec::Payload {
        link: "wrist".into(),
        mass_kg: 1.0,
        com_m: [0.0; 3],
        inertia: [0.0; 6],
        profile: Envelope::Constant { value: 1.0 },
    }];
    let err = validate_schedules(&s, 10.0, 1.0, &Nominal).expect_err("unknown link");
    assert!(err.to_string().contains("plant.schedule[0].link"), "{err}");
    let s = [ScheduleSpec::Payload {
        link: "hand".into(),
        mass_kg: 1.0,
        com_m: [0.0; 3],
        inertia: [1.0, 1.0, 1.0, 2.0, 0.0, 0.0],
        profile: Envelope::Constant { value: 1.0 },
    }];
    let err = validate_schedules(&s, 10.0, 1.0, &Nominal).expect_err("not PSD");
    assert!(
        err.to_string().contains("plant.schedule[0].inertia"),
        "{err}"
    );
}

#[test]
fn link_target_needs_a_direction() {
    let text = EXAMPLE.replace("force = [0.0, 1.0, 0.0]\n", "");
    let doc: Doc = toml::from_str(&text).expect("parses");
    let err = doc.plant.validate(5.0, &Nominal).expect_err("no direction");
    assert!(err.to_string().contains("plant.disturbance[2]"), "{err}");
}

#[test]
fn csv_errors_name_file_line_and_column() {
    let file = Path::new("seq.csv");
    let ok = parse_csv_sequence("t_s,value\n0.0, 1.0\n# comment\n0.5, -2\n", file).expect("ok");
    assert_eq!(ok.times_s, vec![0.0, 0.5]);
    assert_eq!(ok.values, vec![1.0, -2.0]);
    let err = parse_csv_sequence("t_s,value\n0.0, 1.0\n0.5,  x2\n", file).expect_err("bad number");
    assert_eq!(err.to_string(), "seq.csv:3:7: `x2` is not a number");
    let err = parse_csv_sequence("0.0, 1.0\n0.0, 2.0\n", file).expect_err("time not increasing");
    assert!(err.to_string().starts_with("seq.csv:2:1:"), "{err}");
    let err = parse_csv_sequence("0.0, 1.0, 3\n", file).expect_err("three columns");
    assert!(err.to_string().starts_with("seq.csv:1:1:"), "{err}");
    let err = load_csv_sequence(Path::new("/nonexistent/seq.csv")).expect_err("missing");
    assert!(err.to_string().contains("/nonexistent/seq.csv"), "{err}");
}

#[test]
fn envelope_values() {
    let w = Envelope::Window {
        start_s: 1.0,
        end_s: 2.0,
    };
    assert_eq!(
        (w.at(0.99), w.at(1.0), w.at(1.99), w.at(2.0)),
        (0.0, 1.0, 1.0, 0.0)
    );
    let r = Envelope::Ramp {
        start_s: 1.0,
        end_s: 3.0,
        from: 0.0,
        to: 1.0,
    };
    assert_eq!((r.at(0.0), r.at(2.0), r.at(4.0)), (0.0, 0.5, 1.0));
}
