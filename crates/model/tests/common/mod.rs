//! Shared helpers for the integration tests.
#![allow(dead_code)]

use feasible_model::Robot;

/// Absolute path of a file relative to the crate.
pub fn path(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// Loads a robot relative to the crate, panicking with the error message.
pub fn load(rel: &str) -> Robot {
    Robot::from_urdf_file(path(rel)).unwrap_or_else(|e| panic!("{e}"))
}

/// The URDFs the property tests run on.
pub const ROBOTS: [&str; 6] = [
    "../../robots/planar2.urdf",
    "../../robots/arm3.urdf",
    "../../robots/arm7.urdf",
    "tests/urdf/panda_like.urdf",
    "tests/urdf/ur_like.urdf",
    "tests/urdf/mobile_like.urdf",
];

/// Maps unit-interval samples onto the joint ranges (continuous: [-pi, pi]).
pub fn config_from_unit(robot: &Robot, u: &[f64]) -> Vec<f64> {
    robot
        .limits()
        .iter()
        .zip(u)
        .map(|(l, &s)| {
            if l.lower.is_finite() && l.upper.is_finite() {
                l.lower + s * (l.upper - l.lower)
            } else {
                -std::f64::consts::PI + s * 2.0 * std::f64::consts::PI
            }
        })
        .collect()
}

/// A small deterministic generator (SplitMix64) for fixed test inputs.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-a, a].
    pub fn symmetric(&mut self, a: f64) -> f64 {
        a * (2.0 * self.uniform() - 1.0)
    }

    /// A vector of `n` values uniform in [-a, a].
    pub fn vec(&mut self, n: usize, a: f64) -> Vec<f64> {
        (0..n).map(|_| self.symmetric(a)).collect()
    }

    /// A random configuration within the joint limits.
    pub fn config(&mut self, robot: &Robot) -> Vec<f64> {
        let u: Vec<f64> = (0..robot.dof()).map(|_| self.uniform()).collect();
        config_from_unit(robot, &u)
    }
}
