//! The analytic and paper plants do not allocate in `advance` after
//! construction (schedules, disturbances and link wrenches included); the
//! rapier plant's own code does not either, but rapier allocates inside its
//! step (e.g. a fresh LU factor of the multibody mass matrix), which is
//! reported, not asserted.

use std::path::Path;

use feasible_model::Robot;
use feasible_plant::spec::{
    DecayingDisturbance, DisturbanceSpec, Envelope, PulseDisturbance, RandomDisturbance,
    ScheduleSpec,
};
use feasible_plant::{AnalyticPlant, PaperModel, PaperPlant, Plant, PlantConfig, RapierPlant};
use feasible_testkit::count;

fn allocations_during(f: impl FnOnce()) -> u64 {
    count(f).1
}

fn config() -> PlantConfig {
    PlantConfig {
        disturbances: vec![
            DisturbanceSpec::Random(RandomDisturbance {
                joint: Some("elbow".into()),
                link: None,
                force: None,
                torque: None,
                point: None,
                bound: 1.0,
                amplitude: 1.0,
                seed: 3,
                sample_period_s: 1e-3,
                bandwidth_hz: Some(10.0),
                end_s: None,
            }),
            DisturbanceSpec::Pulse(PulseDisturbance {
                joint: None,
                link: Some("fore_link".into()),
                force: Some([0.0, 0.0, 1.0]),
                torque: None,
                point: Some([0.4, 0.0, 0.0]),
                bound: 100.0,
                start_s: 0.002,
                duration_s: 0.01,
                impulse: 0.5,
            }),
        ],
        schedules: vec![ScheduleSpec::Payload {
            link: "fore_link".into(),
            mass_kg: 0.5,
            com_m: [0.4, 0.0, 0.0],
            inertia: [0.0; 6],
            profile: Envelope::Ramp {
                start_s: 0.0,
                end_s: 0.02,
                from: 0.0,
                to: 1.0,
            },
        }],
        ..PlantConfig::default()
    }
}

#[test]
fn advance_does_not_allocate() {
    let robot = Robot::from_urdf_file(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/planar2.urdf"),
    )
    .expect("planar2");
    let u = [1.0, 0.5];
    let mut a = AnalyticPlant::new(&robot, &config(), &[-1.0, 0.3], &[0.0, 0.0]).expect("analytic");
    a.advance(&u, 1e-3).expect("warm-up step");
    let n = allocations_during(|| {
        for _ in 0..30 {
            a.advance(&u, 1e-3).expect("step");
        }
    });
    assert_eq!(n, 0, "analytic plant allocated {n} times in 30 periods");

    let d = vec![DisturbanceSpec::Decaying(DecayingDisturbance {
        joint: Some("0".into()),
        link: None,
        force: None,
        torque: None,
        point: None,
        bound: 1.0,
        scale: 1.0,
    })];
    let mut p = PaperPlant::new(PaperModel::Example2, &[0.1], &d, Path::new(".")).expect("paper");
    let n = allocations_during(|| {
        for _ in 0..30 {
            p.advance(&[-1.0], 1.0).expect("step");
        }
    });
    assert_eq!(n, 0, "paper plant allocated {n} times");

    let mut r = RapierPlant::new(&robot, &config(), &[-1.0, 0.3], &[0.0, 0.0]).expect("rapier");
    r.advance(&u, 1e-3).expect("warm-up step");
    let n = allocations_during(|| {
        for _ in 0..30 {
            r.advance(&u, 1e-3).expect("step");
        }
    });
    println!("rapier plant: {n} allocations in 30 periods of 10 substeps (inside rapier's step)");
}
