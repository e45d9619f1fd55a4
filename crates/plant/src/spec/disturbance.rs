//! Disturbance profiles `d(t)` as scenario data.
//!
//! Every profile produces a scalar signal `s(t)` (or `s_k` for the paper's
//! decaying sequence) and is applied to one target:
//!
//! * `joint = "name"`: a generalized force on that joint, `d = s(t)` in N m
//!   (revolute/continuous) or N (prismatic); for the paper's difference-equation
//!   plants `joint` names the state index (`"0"`, `"1"`, ...), and `s` is added
//!   to that state component;
//! * `link = "name"`: an external wrench on that link,
//!   `F = s(t) * force` (world frame, N per unit signal), `T = s(t) * torque`
//!   (world frame, N m per unit signal), the force acting at `point` (link
//!   frame, m; default the link origin).
//!
//! Each profile declares `bound`, an upper bound on `|s(t)|`; validation
//! checks the declared parameters against it (the CSV sequence when loaded).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::SpecError;

/// Where a disturbance acts, as resolved from the `joint` / `link` fields.
#[derive(Debug, Clone, PartialEq)]
pub enum TargetSpec<'a> {
    /// A generalized force on the named joint (or state index of a paper plant).
    Joint(&'a str),
    /// An external wrench on the named link.
    Link {
        /// Link name.
        link: &'a str,
        /// Force per unit signal, world frame (N).
        force: [f64; 3],
        /// Torque per unit signal, world frame (N m).
        torque: [f64; 3],
        /// Point of application of the force, link frame (m).
        point: [f64; 3],
    },
}

macro_rules! disturbance_struct {
    (
        $(#[$meta:meta])*
        $name:ident {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            /// Joint the generalized force acts on (exclusive with `link`).
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub joint: Option<String>,
            /// Link the external wrench acts on (exclusive with `joint`).
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub link: Option<String>,
            /// Force per unit signal on `link`, world frame (N).
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub force: Option<[f64; 3]>,
            /// Torque per unit signal on `link`, world frame (N m).
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub torque: Option<[f64; 3]>,
            /// Point of application on `link`, link frame (m); default origin.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub point: Option<[f64; 3]>,
            /// Declared bound on the magnitude of the signal.
            pub bound: f64,
            $( $(#[$fmeta])* pub $field : $ty, )*
        }

        impl Targeted for $name {
            fn target_fields(&self) -> TargetFields<'_> {
                TargetFields {
                    joint: self.joint.as_deref(),
                    link: self.link.as_deref(),
                    force: self.force,
                    torque: self.torque,
                    point: self.point,
                    bound: self.bound,
                }
            }
        }
    };
}

/// The target fields common to all disturbance kinds (borrowed view).
#[derive(Debug, Clone, Copy)]
struct TargetFields<'a> {
    joint: Option<&'a str>,
    link: Option<&'a str>,
    force: Option<[f64; 3]>,
    torque: Option<[f64; 3]>,
    point: Option<[f64; 3]>,
    bound: f64,
}

trait Targeted {
    fn target_fields(&self) -> TargetFields<'_>;
}

disturbance_struct!(
    /// `d(t) = value`.
    ConstantDisturbance {
        /// The constant signal.
        value: f64,
    }
);

disturbance_struct!(
    /// `d(t) = before` for `t < at_s`, `value` afterwards.
    StepDisturbance {
        /// Switching time (s).
        at_s: f64,
        /// Signal after the step.
        value: f64,
        /// Signal before the step (default 0).
        #[serde(default)]
        before: f64,
    }
);

disturbance_struct!(
    /// A push: `d(t) = impulse / duration_s` on `[start_s, start_s + duration_s)`, 0 elsewhere.
    PulseDisturbance {
        /// Start of the push (s).
        start_s: f64,
        /// Length of the push (s), > 0.
        duration_s: f64,
        /// Time integral of the signal over the push (N m s, N s, or unit s).
        impulse: f64,
    }
);

disturbance_struct!(
    /// `d(t) = offset + amplitude * sin(2 pi frequency_hz (t - start_s) + phase_rad)` for `t >= start_s`, 0 before.
    SinusoidDisturbance {
        /// Amplitude of the oscillation.
        amplitude: f64,
        /// Frequency (Hz), > 0.
        frequency_hz: f64,
        /// Phase at `start_s` (rad).
        #[serde(default)]
        phase_rad: f64,
        /// Constant offset added to the oscillation.
        #[serde(default)]
        offset: f64,
        /// Time at which the oscillation starts (s).
        #[serde(default)]
        start_s: f64,
    }
);

disturbance_struct!(
    /// Bounded random: a new uniform sample in `[-amplitude, amplitude]` every
    /// `sample_period_s`, held in between, optionally low-passed by a first-order
    /// filter of corner `bandwidth_hz` (a convex combination of samples, so the
    /// filtered signal stays within the amplitude too).
    RandomDisturbance {
        /// Half-width of the uniform distribution.
        amplitude: f64,
        /// Seed of the generator (runs with equal seeds are identical).
        seed: u64,
        /// Time between samples (s), > 0.
        sample_period_s: f64,
        /// Optional corner frequency of the first-order filter (Hz), > 0.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        bandwidth_hz: Option<f64>,
        /// Optional end (s), > 0: the samples that start at or after it are 0, so that a
        /// run can show what follows a disturbance (every lost certificate regained).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        end_s: Option<f64>,
    }
);

disturbance_struct!(
    /// The paper's decaying disturbance `p_k = scale / k`: over controller period
    /// `k` (0-based, from `x_k` to `x_{k+1}`) the plant applies `p_{k+1} = scale / (k + 1)`.
    DecayingDisturbance {
        /// Numerator of `scale / k` (the paper uses 1).
        #[serde(default = "one")]
        scale: f64,
    }
);

disturbance_struct!(
    /// A sequence read from a CSV file with rows `t_s, value` (optional header
    /// line): the value of a row holds from its time until the next row's time;
    /// the last row holds to the end. Zero before the first row.
    CsvDisturbance {
        /// Path of the CSV file (relative paths are resolved by the scenario
        /// loader against the scenario file's folder).
        path: PathBuf,
    }
);

fn one() -> f64 {
    1.0
}

/// One disturbance profile of a scenario (`[[plant.disturbance]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum DisturbanceSpec {
    /// Constant signal.
    Constant(ConstantDisturbance),
    /// Step change at a given time.
    Step(StepDisturbance),
    /// A push of given impulse and duration.
    Pulse(PulseDisturbance),
    /// Sinusoid with offset.
    Sinusoid(SinusoidDisturbance),
    /// Seeded bounded random, optional bandwidth.
    Random(RandomDisturbance),
    /// The paper's `p_k = scale / k`.
    Decaying(DecayingDisturbance),
    /// A sequence read from a CSV file.
    Csv(CsvDisturbance),
}

impl DisturbanceSpec {
    /// The kind word as written in the scenario file.
    pub fn kind(&self) -> &'static str {
        match self {
            DisturbanceSpec::Constant(_) => "constant",
            DisturbanceSpec::Step(_) => "step",
            DisturbanceSpec::Pulse(_) => "pulse",
            DisturbanceSpec::Sinusoid(_) => "sinusoid",
            DisturbanceSpec::Random(_) => "random",
            DisturbanceSpec::Decaying(_) => "decaying",
            DisturbanceSpec::Csv(_) => "csv",
        }
    }

    fn fields(&self) -> TargetFields<'_> {
        match self {
            DisturbanceSpec::Constant(s) => s.target_fields(),
            DisturbanceSpec::Step(s) => s.target_fields(),
            DisturbanceSpec::Pulse(s) => s.target_fields(),
            DisturbanceSpec::Sinusoid(s) => s.target_fields(),
            DisturbanceSpec::Random(s) => s.target_fields(),
            DisturbanceSpec::Decaying(s) => s.target_fields(),
            DisturbanceSpec::Csv(s) => s.target_fields(),
        }
    }

    /// The declared bound on `|s(t)|`.
    pub fn bound(&self) -> f64 {
        self.fields().bound
    }

    /// The target, or an error if `joint`/`link` are both or neither given, or
    /// wrench fields are given for a joint target.
    pub fn target(&self) -> Result<TargetSpec<'_>, SpecError> {
        let f = self.fields();
        let err = |reason: &str| SpecError::Field {
            field: "joint/link".into(),
            reason: format!("{} disturbance: {reason}", self.kind()),
        };
        match (f.joint, f.link) {
            (Some(j), None) => {
                if f.force.is_some() || f.torque.is_some() || f.point.is_some() {
                    return Err(err(
                        "`force`, `torque` and `point` apply to a `link` target, not a `joint`",
                    ));
                }
                Ok(TargetSpec::Joint(j))
            }
            (None, Some(l)) => {
                let force = f.force.unwrap_or([0.0; 3]);
                let torque = f.torque.unwrap_or([0.0; 3]);
                if force.iter().chain(torque.iter()).all(|v| *v == 0.0) {
                    return Err(err(
                        "a `link` target needs a nonzero `force` or `torque` (per unit signal)",
                    ));
                }
                Ok(TargetSpec::Link {
                    link: l,
                    force,
                    torque,
                    point: f.point.unwrap_or([0.0; 3]),
                })
            }
            (Some(_), Some(_)) => Err(err("give either `joint` or `link`, not both")),
            (None, None) => Err(err(
                "missing target: give `joint = \"...\"` or `link = \"...\"`",
            )),
        }
    }

    /// Largest `|s(t)|` the declared parameters can produce (for CSV: unknown until
    /// loaded, returns `None`).
    pub fn peak(&self) -> Option<f64> {
        Some(match self {
            DisturbanceSpec::Constant(s) => s.value.abs(),
            DisturbanceSpec::Step(s) => s.value.abs().max(s.before.abs()),
            DisturbanceSpec::Pulse(s) => (s.impulse / s.duration_s).abs(),
            DisturbanceSpec::Sinusoid(s) => s.offset.abs() + s.amplitude.abs(),
            DisturbanceSpec::Random(s) => s.amplitude.abs(),
            DisturbanceSpec::Decaying(s) => s.scale.abs(),
            DisturbanceSpec::Csv(_) => return None,
        })
    }

    /// Checks the fields (finite, positive where they must be) and that the
    /// declared bound covers the profile. Errors name the field.
    pub fn validate(&self) -> Result<(), SpecError> {
        self.target()?;
        let f = self.fields();
        let kind = self.kind();
        let bad = |field: &str, reason: String| SpecError::Field {
            field: field.into(),
            reason: format!("{kind} disturbance: {reason}"),
        };
        finite3(f.force, "force").map_err(|r| bad("force", r))?;
        finite3(f.torque, "torque").map_err(|r| bad("torque", r))?;
        finite3(f.point, "point").map_err(|r| bad("point", r))?;
        if !(f.bound.is_finite() && f.bound >= 0.0) {
            return Err(bad(
                "bound",
                format!("must be finite and >= 0, got {}", f.bound),
            ));
        }
        let check = |field: &str, v: f64, positive: bool| -> Result<(), SpecError> {
            if !v.is_finite() || (positive && v <= 0.0) {
                let want = if positive { "finite and > 0" } else { "finite" };
                return Err(bad(field, format!("must be {want}, got {v}")));
            }
            Ok(())
        };
        match self {
            DisturbanceSpec::Constant(s) => check("value", s.value, false)?,
            DisturbanceSpec::Step(s) => {
                check("at_s", s.at_s, false)?;
                check("value", s.value, false)?;
                check("before", s.before, false)?;
            }
            DisturbanceSpec::Pulse(s) => {
                check("start_s", s.start_s, false)?;
                check("duration_s", s.duration_s, true)?;
                check("impulse", s.impulse, false)?;
            }
            DisturbanceSpec::Sinusoid(s) => {
                check("amplitude", s.amplitude, false)?;
                check("frequency_hz", s.frequency_hz, true)?;
                check("phase_rad", s.phase_rad, false)?;
                check("offset", s.offset, false)?;
                check("start_s", s.start_s, false)?;
            }
            DisturbanceSpec::Random(s) => {
                check("amplitude", s.amplitude, false)?;
                check("sample_period_s", s.sample_period_s, true)?;
                if let Some(b) = s.bandwidth_hz {
                    check("bandwidth_hz", b, true)?;
                }
                if let Some(e) = s.end_s {
                    check("end_s", e, true)?;
                }
            }
            DisturbanceSpec::Decaying(s) => check("scale", s.scale, false)?,
            DisturbanceSpec::Csv(_) => {}
        }
        if let Some(peak) = self.peak()
            && peak > f.bound * (1.0 + 1e-12)
        {
            return Err(bad(
                "bound",
                format!(
                    "the profile reaches {peak}, above its declared bound {}",
                    f.bound
                ),
            ));
        }
        Ok(())
    }
}

fn finite3(v: Option<[f64; 3]>, name: &str) -> Result<(), String> {
    match v {
        Some(a) if a.iter().any(|x| !x.is_finite()) => {
            Err(format!("`{name}` must be finite, got {a:?}"))
        }
        _ => Ok(()),
    }
}
