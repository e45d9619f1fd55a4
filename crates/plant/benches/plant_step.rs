//! criterion benchmarks of one plant period: the analytic plant (our RNEA /
//! forward dynamics, semi-implicit Euler) and the rapier multibody plant, for planar2 and
//! arm7, holding a constant input over one 1 ms period integrated with one 1 ms step (the
//! plant rate of `scenarios/arm7-reach-push.toml`).
//!
//! `cargo bench -p feasible-plant --bench plant_step` (release). The plant restarts from
//! its initial state every 100 periods (untimed) so the arm never drifts far; figures are
//! in BENCHMARKS.md.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use feasible_model::Robot;
use feasible_plant::{AnalyticPlant, Plant, PlantConfig, RapierPlant};

/// Plant period and integration step (s).
const PERIOD_S: f64 = 1e-3;
/// Periods between untimed restarts.
const RESTART_EVERY: u64 = 100;

fn robot(file: &str) -> Robot {
    let path = format!("{}/../../robots/{file}", env!("CARGO_MANIFEST_DIR"));
    Robot::from_urdf_file(&path).expect("robot URDF")
}

fn config() -> PlantConfig {
    PlantConfig {
        step_s: PERIOD_S,
        ..PlantConfig::default()
    }
}

/// Time `iters` periods of `plant` from `x0` with input `u`.
fn periods(plant: &mut dyn Plant, x0: &[f64], u: &[f64], iters: u64) -> Duration {
    let mut total = Duration::ZERO;
    plant.reset(x0).expect("reset");
    for i in 0..iters {
        if i > 0 && i % RESTART_EVERY == 0 {
            plant.reset(x0).expect("reset");
        }
        let t0 = Instant::now();
        plant.advance(black_box(u), PERIOD_S).expect("advance");
        total += t0.elapsed();
    }
    total
}

fn plant_step(crit: &mut Criterion) {
    let mut g = crit.benchmark_group("plant_step");
    for file in ["planar2.urdf", "arm7.urdf"] {
        let r = robot(file);
        let n = r.dof();
        let name = file.trim_end_matches(".urdf");
        // Middle of the joint range (0 where unbounded), at rest; a small constant torque.
        let (lo, hi) = (r.position_lower(), r.position_upper());
        let q0: Vec<f64> = (0..n)
            .map(|i| {
                let mid = 0.5 * (lo[i] + hi[i]);
                if mid.is_finite() { mid } else { 0.0 }
            })
            .collect();
        let qd0 = vec![0.0; n];
        let x0: Vec<f64> = q0.iter().chain(&qd0).copied().collect();
        let u = vec![0.1; n];
        let mut analytic = AnalyticPlant::new(&r, &config(), &q0, &qd0).expect("analytic plant");
        g.bench_function(format!("analytic/{name}"), |b| {
            b.iter_custom(|iters| periods(&mut analytic, &x0, &u, iters));
        });
        let mut rapier = RapierPlant::new(&r, &config(), &q0, &qd0).expect("rapier plant");
        g.bench_function(format!("rapier/{name}"), |b| {
            b.iter_custom(|iters| periods(&mut rapier, &x0, &u, iters));
        });
    }
    g.finish();
}

criterion_group!(benches, plant_step);
criterion_main!(benches);
