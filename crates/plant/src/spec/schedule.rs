//! Parameter schedules `p(t)` as scenario data.
//!
//! Each schedule moves one group of parameters from its nominal value towards a
//! declared target, weighted by an envelope `e(t)` (`profile = { kind = ... }`):
//!
//! * `payload`: a rigid payload on `link` with `mass_kg`, `com_m` and `inertia`
//!   (about its centre of mass, link axes); the plant carries `e(t)` times it
//!   (mass and inertia scaled by `e(t)`, centre of mass fixed): a step `0 -> 1`
//!   picks it up, `1 -> 0` drops it, `window` picks it up and drops it again;
//! * `mass-scale`: the mass and inertia of `link` (or every link, `link = "*"`)
//!   multiplied by `1 + e(t) (scale - 1)`;
//! * `damping` / `friction`: joint viscous damping (N m s/rad) / Coulomb friction
//!   (N m) moved to `nominal + e(t) (value - nominal)`.
//!
//! The deviation `theta(t) = p(t) - p_N` is measured as in the second
//! paper (p enters the equations linearly): per link the ten standard
//! inertial parameters `(m, m c, I_o)` (mass, first moment, inertia about the
//! link origin, in link axes; SI units), per joint damping and friction; the
//! ball is `||theta(t)||_2 <= theta_m` over the run.

use serde::{Deserialize, Serialize};

use crate::error::SpecError;

/// Envelope `e(t)` of a schedule (dimensionless weight).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Envelope {
    /// `e(t) = value`.
    Constant {
        /// The weight (default 1).
        #[serde(default = "one")]
        value: f64,
    },
    /// `e(t) = from` for `t < at_s`, `to` afterwards.
    Step {
        /// Switching time (s).
        at_s: f64,
        /// Weight before the step (default 0).
        #[serde(default)]
        from: f64,
        /// Weight after the step (default 1).
        #[serde(default = "one")]
        to: f64,
    },
    /// `e(t) = 1` on `[start_s, end_s)`, 0 elsewhere (pick up, then drop).
    Window {
        /// Pick-up time (s).
        start_s: f64,
        /// Drop time (s), > `start_s`.
        end_s: f64,
    },
    /// Linear from `from` at `start_s` to `to` at `end_s`, constant outside.
    Ramp {
        /// Start of the ramp (s).
        start_s: f64,
        /// End of the ramp (s), > `start_s`.
        end_s: f64,
        /// Weight before and at the start (default 0).
        #[serde(default)]
        from: f64,
        /// Weight at and after the end (default 1).
        #[serde(default = "one")]
        to: f64,
    },
    /// `e(t) = offset + amplitude sin(2 pi frequency_hz t + phase_rad)`.
    Sinusoid {
        /// Mean weight.
        #[serde(default)]
        offset: f64,
        /// Amplitude of the weight.
        amplitude: f64,
        /// Frequency (Hz), > 0.
        frequency_hz: f64,
        /// Phase at t = 0 (rad).
        #[serde(default)]
        phase_rad: f64,
    },
}

fn one() -> f64 {
    1.0
}

impl Envelope {
    /// The weight at time `t` (s). Allocation-free.
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Envelope::Constant { value } => value,
            Envelope::Step { at_s, from, to } => {
                if t < at_s {
                    from
                } else {
                    to
                }
            }
            Envelope::Window { start_s, end_s } => {
                if t >= start_s && t < end_s {
                    1.0
                } else {
                    0.0
                }
            }
            Envelope::Ramp {
                start_s,
                end_s,
                from,
                to,
            } => {
                if t <= start_s {
                    from
                } else if t >= end_s {
                    to
                } else {
                    from + (to - from) * (t - start_s) / (end_s - start_s)
                }
            }
            Envelope::Sinusoid {
                offset,
                amplitude,
                frequency_hz,
                phase_rad,
            } => offset + amplitude * (std::f64::consts::TAU * frequency_hz * t + phase_rad).sin(),
        }
    }

    /// Times at which the envelope switches or bends (used for sampling the ball check).
    fn breakpoints(&self, out: &mut Vec<f64>) {
        match *self {
            Envelope::Constant { .. } | Envelope::Sinusoid { .. } => {}
            Envelope::Step { at_s, .. } => out.push(at_s),
            Envelope::Window { start_s, end_s } | Envelope::Ramp { start_s, end_s, .. } => {
                out.push(start_s);
                out.push(end_s);
            }
        }
    }

    fn period(&self) -> Option<f64> {
        match *self {
            Envelope::Sinusoid { frequency_hz, .. } => Some(1.0 / frequency_hz),
            _ => None,
        }
    }

    fn validate(&self) -> Result<(), String> {
        let fin = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("profile.{name} must be finite, got {v}"))
            }
        };
        match *self {
            Envelope::Constant { value } => fin("value", value),
            Envelope::Step { at_s, from, to } => {
                fin("at_s", at_s)?;
                fin("from", from)?;
                fin("to", to)
            }
            Envelope::Window { start_s, end_s } | Envelope::Ramp { start_s, end_s, .. } => {
                fin("start_s", start_s)?;
                fin("end_s", end_s)?;
                if let Envelope::Ramp { from, to, .. } = *self {
                    fin("from", from)?;
                    fin("to", to)?;
                }
                if end_s <= start_s {
                    return Err(format!(
                        "profile.end_s ({end_s}) must be after profile.start_s ({start_s})"
                    ));
                }
                Ok(())
            }
            Envelope::Sinusoid {
                offset,
                amplitude,
                frequency_hz,
                phase_rad,
            } => {
                fin("offset", offset)?;
                fin("amplitude", amplitude)?;
                fin("phase_rad", phase_rad)?;
                if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
                    return Err(format!(
                        "profile.frequency_hz must be finite and > 0, got {frequency_hz}"
                    ));
                }
                Ok(())
            }
        }
    }
}

/// One parameter schedule of a scenario (`[[plant.schedule]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ScheduleSpec {
    /// A payload rigidly attached to a link, weighted by the envelope.
    Payload {
        /// Link carrying the payload.
        link: String,
        /// Payload mass (kg), >= 0.
        mass_kg: f64,
        /// Payload centre of mass in the link frame (m).
        #[serde(default)]
        com_m: [f64; 3],
        /// Payload inertia about its centre of mass, link axes:
        /// `[ixx, iyy, izz, ixy, ixz, iyz]` (kg m^2), positive semidefinite.
        #[serde(default)]
        inertia: [f64; 6],
        /// Envelope `e(t)`.
        profile: Envelope,
    },
    /// Mass (and inertia) of a link scaled by `1 + e(t) (scale - 1)`.
    MassScale {
        /// Link name, or `"*"` for every link.
        link: String,
        /// Scale at full envelope, > 0.
        scale: f64,
        /// Envelope `e(t)`.
        profile: Envelope,
    },
    /// Joint viscous damping moved to `nominal + e(t) (value - nominal)`.
    Damping {
        /// Joint name.
        joint: String,
        /// Damping at full envelope (N m s/rad or N s/m), >= 0.
        value: f64,
        /// Envelope `e(t)`.
        profile: Envelope,
    },
    /// Joint Coulomb friction moved to `nominal + e(t) (value - nominal)`.
    Friction {
        /// Joint name.
        joint: String,
        /// Friction at full envelope (N m or N), >= 0.
        value: f64,
        /// Envelope `e(t)`.
        profile: Envelope,
    },
}

/// Nominal inertial and joint parameters, as needed to measure `theta(t)`.
///
/// Implemented for the model's `Robot`; tests and the paper plants may provide their own.
pub trait NominalParameters {
    /// Names of all links with inertia.
    fn link_names(&self) -> Vec<String>;
    /// Nominal `(mass, com, inertia about com [ixx, iyy, izz, ixy, ixz, iyz])` of a link, link frame.
    fn link_inertial(&self, link: &str) -> Option<(f64, [f64; 3], [f64; 6])>;
    /// Nominal `(damping, friction)` of a joint.
    fn joint_dynamics(&self, joint: &str) -> Option<(f64, f64)>;
}

/// The ten standard inertial parameters `(m, m c, I_o)` of a body given its mass,
/// centre of mass and inertia about the centre of mass (parallel-axis theorem).
pub fn standard_parameters(mass: f64, com: [f64; 3], inertia_com: [f64; 6]) -> [f64; 10] {
    let [cx, cy, cz] = com;
    let [ixx, iyy, izz, ixy, ixz, iyz] = inertia_com;
    [
        mass,
        mass * cx,
        mass * cy,
        mass * cz,
        ixx + mass * (cy * cy + cz * cz),
        iyy + mass * (cx * cx + cz * cz),
        izz + mass * (cx * cx + cy * cy),
        ixy - mass * cx * cy,
        ixz - mass * cx * cz,
        iyz - mass * cy * cz,
    ]
}

impl ScheduleSpec {
    /// The kind word as written in the scenario file.
    pub fn kind(&self) -> &'static str {
        match self {
            ScheduleSpec::Payload { .. } => "payload",
            ScheduleSpec::MassScale { .. } => "mass-scale",
            ScheduleSpec::Damping { .. } => "damping",
            ScheduleSpec::Friction { .. } => "friction",
        }
    }

    /// The envelope of this schedule.
    pub fn profile(&self) -> &Envelope {
        match self {
            ScheduleSpec::Payload { profile, .. }
            | ScheduleSpec::MassScale { profile, .. }
            | ScheduleSpec::Damping { profile, .. }
            | ScheduleSpec::Friction { profile, .. } => profile,
        }
    }

    /// Checks the fields of this schedule alone (finite, signs, PSD inertia).
    pub fn validate_fields(&self) -> Result<(), SpecError> {
        let kind = self.kind();
        let bad = |field: &str, reason: String| SpecError::Field {
            field: field.into(),
            reason: format!("{kind} schedule: {reason}"),
        };
        self.profile().validate().map_err(|r| bad("profile", r))?;
        match self {
            ScheduleSpec::Payload {
                mass_kg,
                com_m,
                inertia,
                ..
            } => {
                if !(mass_kg.is_finite() && *mass_kg >= 0.0) {
                    return Err(bad(
                        "mass_kg",
                        format!("must be finite and >= 0, got {mass_kg}"),
                    ));
                }
                if com_m.iter().any(|v| !v.is_finite()) {
                    return Err(bad("com_m", format!("must be finite, got {com_m:?}")));
                }
                if !inertia_is_psd(inertia) {
                    return Err(bad(
                        "inertia",
                        format!(
                            "[ixx, iyy, izz, ixy, ixz, iyz] = {inertia:?} is not a finite positive semidefinite inertia"
                        ),
                    ));
                }
            }
            ScheduleSpec::MassScale { scale, .. } => {
                if !(scale.is_finite() && *scale > 0.0) {
                    return Err(bad("scale", format!("must be finite and > 0, got {scale}")));
                }
            }
            ScheduleSpec::Damping { value, .. } | ScheduleSpec::Friction { value, .. } => {
                if !(value.is_finite() && *value >= 0.0) {
                    return Err(bad(
                        "value",
                        format!("must be finite and >= 0, got {value}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Whether `[ixx, iyy, izz, ixy, ixz, iyz]` is finite and positive semidefinite
/// (Sylvester on all principal minors, with a small relative tolerance).
pub fn inertia_is_psd(i: &[f64; 6]) -> bool {
    if i.iter().any(|v| !v.is_finite()) {
        return false;
    }
    let [xx, yy, zz, xy, xz, yz] = *i;
    let scale = xx.abs().max(yy.abs()).max(zz.abs()).max(1e-300);
    let tol = 1e-9 * scale;
    let m2a = xx * yy - xy * xy;
    let m2b = xx * zz - xz * xz;
    let m2c = yy * zz - yz * yz;
    let det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    xx >= -tol
        && yy >= -tol
        && zz >= -tol
        && m2a >= -tol * scale
        && m2b >= -tol * scale
        && m2c >= -tol * scale
        && det >= -tol * scale * scale
}

/// Largest `||theta(t)||_2` over `[0, duration_s]` and the first time it is reached.
///
/// Evaluated at every breakpoint (just before and at it), at the ends, and on a
/// grid of 1/256 of the shortest sinusoid period (a relative sampling error
/// below 1e-4 on a sinusoidal peak).
pub fn peak_deviation(
    schedules: &[ScheduleSpec],
    duration_s: f64,
    nominal: &dyn NominalParameters,
) -> Result<(f64, f64), SpecError> {
    let mut times = vec![0.0, duration_s.max(0.0)];
    let mut min_period = f64::INFINITY;
    for s in schedules {
        let mut bp = Vec::new();
        s.profile().breakpoints(&mut bp);
        for t in bp {
            if (0.0..=duration_s).contains(&t) {
                times.push(t);
                times.push((t - 1e-9).max(0.0));
            }
        }
        if let Some(p) = s.profile().period() {
            min_period = min_period.min(p);
        }
    }
    if min_period.is_finite() && duration_s > 0.0 {
        let dt = min_period / 256.0;
        let n = ((duration_s / dt).ceil() as usize).min(4_000_000);
        for i in 0..=n {
            times.push((i as f64 * dt).min(duration_s));
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    // Resolve the links of every schedule once.
    let all_links = nominal.link_names();
    let mut best = (0.0_f64, 0.0_f64);
    // Deviation accumulators keyed by name (few entries: linear scan is fine here).
    let mut links: Vec<(String, [f64; 10])> = Vec::new();
    let mut joints: Vec<(String, [f64; 2])> = Vec::new();
    for &t in &times {
        links.clear();
        joints.clear();
        for (idx, s) in schedules.iter().enumerate() {
            let e = s.profile().at(t);
            match s {
                ScheduleSpec::Payload {
                    link,
                    mass_kg,
                    com_m,
                    inertia,
                    ..
                } => {
                    if nominal.link_inertial(link).is_none() {
                        return Err(unknown(idx, s, "link", link));
                    }
                    let p = standard_parameters(*mass_kg, *com_m, *inertia);
                    add10(&mut links, link, &p, e);
                }
                ScheduleSpec::MassScale { link, scale, .. } => {
                    let one_link = [link.clone()];
                    let names: &[String] = if link == "*" { &all_links } else { &one_link };
                    for name in names {
                        let (m, c, i) = nominal
                            .link_inertial(name)
                            .ok_or_else(|| unknown(idx, s, "link", name))?;
                        let p = standard_parameters(m, c, i);
                        add10(&mut links, name, &p, e * (scale - 1.0));
                    }
                }
                ScheduleSpec::Damping { joint, value, .. }
                | ScheduleSpec::Friction { joint, value, .. } => {
                    let (d, f) = nominal
                        .joint_dynamics(joint)
                        .ok_or_else(|| unknown(idx, s, "joint", joint))?;
                    let (slot, nom) = if matches!(s, ScheduleSpec::Damping { .. }) {
                        (0, d)
                    } else {
                        (1, f)
                    };
                    let entry = match joints.iter_mut().find(|(n, _)| n == joint) {
                        Some(e) => e,
                        None => {
                            joints.push((joint.clone(), [0.0; 2]));
                            joints
                                .last_mut()
                                .ok_or_else(|| unknown(idx, s, "joint", joint))?
                        }
                    };
                    entry.1[slot] += e * (value - nom);
                }
            }
        }
        let sq: f64 = links
            .iter()
            .flat_map(|(_, v)| v.iter())
            .chain(joints.iter().flat_map(|(_, v)| v.iter()))
            .map(|v| v * v)
            .sum();
        let norm = sq.sqrt();
        if norm > best.0 {
            best = (norm, t);
        }
    }
    Ok(best)
}

fn add10(acc: &mut Vec<(String, [f64; 10])>, link: &str, p: &[f64; 10], w: f64) {
    if let Some((_, v)) = acc.iter_mut().find(|(n, _)| n == link) {
        for (a, b) in v.iter_mut().zip(p) {
            *a += w * b;
        }
    } else {
        let mut v = [0.0; 10];
        for (a, b) in v.iter_mut().zip(p) {
            *a = w * b;
        }
        acc.push((link.to_string(), v));
    }
}

fn unknown(idx: usize, s: &ScheduleSpec, what: &str, name: &str) -> SpecError {
    SpecError::Field {
        field: format!("plant.schedule[{idx}].{what}"),
        reason: format!(
            "{} schedule: no {what} named `{name}` in the robot",
            s.kind()
        ),
    }
}

/// Validates a list of schedules against its ball: each schedule's fields, its
/// links/joints, and `max_t ||theta(t)|| <= theta_m` over `[0, duration_s]`.
/// Returns the peak deviation. Errors name `plant.schedule[i].field` or `plant.theta_m`.
pub fn validate_schedules(
    schedules: &[ScheduleSpec],
    theta_m: f64,
    duration_s: f64,
    nominal: &dyn NominalParameters,
) -> Result<f64, SpecError> {
    if !(theta_m.is_finite() && theta_m >= 0.0) {
        return Err(SpecError::Field {
            field: "plant.theta_m".into(),
            reason: format!("must be finite and >= 0, got {theta_m}"),
        });
    }
    for (i, s) in schedules.iter().enumerate() {
        s.validate_fields()
            .map_err(|e| e.within(&format!("plant.schedule[{i}]")))?;
    }
    let (peak, at) = peak_deviation(schedules, duration_s, nominal)?;
    if peak > theta_m * (1.0 + 1e-12) {
        return Err(SpecError::Field {
            field: "plant.theta_m".into(),
            reason: format!(
                "the schedules leave the parameter ball: ||p(t) - p_N|| = {peak:.6} > theta_m = {theta_m} at t = {at:.6} s"
            ),
        });
    }
    Ok(peak)
}
