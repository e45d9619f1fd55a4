//! The plain data the recorder is given: run description, robot geometry, per-step samples.
//!
//! These types know nothing of the controller or the plant; the recorder role fills them
//! from the iceoryx2 messages.

/// A closed interval `[lower, upper]`; an infinite end is "unbounded" and is not drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end (may be `-inf`).
    pub lower: f64,
    /// Upper end (may be `+inf`).
    pub upper: f64,
}

impl Interval {
    /// The interval `[lower, upper]`.
    pub const fn new(lower: f64, upper: f64) -> Self {
        Self { lower, upper }
    }

    /// The symmetric interval `[-bound, bound]`.
    pub const fn symmetric(bound: f64) -> Self {
        Self {
            lower: -bound,
            upper: bound,
        }
    }

    /// `(-inf, inf)`: nothing is drawn.
    pub const UNBOUNDED: Self = Self {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
    };
}

/// What a run is: logged once, statically, when the recorder is created.
///
/// The name lists fix the length of the matching [`StepSample`] slices; an empty list means
/// the field is not recorded (a paper model has no joints, so `joint_names` is empty and the
/// sample's `q`/`qd` are empty). A bound list is either empty (nothing drawn) or as long as
/// its name list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMeta {
    /// Scenario name (also the rerun application id).
    pub scenario: String,
    /// One-paragraph description of the scenario.
    pub description: String,
    /// Robot name, if the model is a robot.
    pub robot: Option<String>,
    /// Certificate parameter `mu` of the suboptimal controller (recorded as metadata).
    pub mu: Option<f64>,
    /// Joint names: one `q`, `q_err`, `qd` series each.
    pub joint_names: Vec<String>,
    /// Unit of each joint's position (`rad` for a revolute joint, `m` for a prismatic one);
    /// empty: `rad` for every joint. Velocities are in this unit per second, inputs and
    /// disturbances in `N m` (`rad`) or `N` (`m`).
    pub joint_units: Vec<String>,
    /// Controller state names (`x`, e.g. `x1, x2` for the paper's models).
    pub state_names: Vec<String>,
    /// Input names (`u`; the joint names for a robot).
    pub input_names: Vec<String>,
    /// Disturbance channel names (`d`).
    pub disturbance_names: Vec<String>,
    /// Names of the plant parameters `p(t)` that are recorded.
    pub parameter_names: Vec<String>,
    /// Position limits per joint (empty: none drawn).
    pub q_bounds: Vec<Interval>,
    /// Limits of the joint error `q - q*` per joint (the controller's state constraint;
    /// empty: none drawn).
    pub q_err_bounds: Vec<Interval>,
    /// Velocity limits per joint (empty: none drawn).
    pub qd_bounds: Vec<Interval>,
    /// State constraints per state (empty: none drawn).
    pub x_bounds: Vec<Interval>,
    /// Input constraints per input (empty: none drawn).
    pub u_bounds: Vec<Interval>,
    /// The word of each mode code (`mode_names[c]` for [`StepSample::mode_code`] `c`), shown
    /// in the mode series' legend; empty: the legend shows the bare code.
    pub mode_names: Vec<String>,
}

/// What kind of run a recording holds, which fixes its blueprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// A robot: joints, a 3-D view.
    Robot,
    /// A model without joints (the paper's scalar examples): state and input figures.
    Model,
}

impl RunMeta {
    /// A robot when it names joints or a robot.
    pub fn kind(&self) -> RunKind {
        if self.robot.is_some() || !self.joint_names.is_empty() {
            RunKind::Robot
        } else {
            RunKind::Model
        }
    }
}

/// A rigid pose: `parent_from_child` as translation (metres) and unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPose {
    /// Translation `[x, y, z]` in metres.
    pub translation: [f64; 3],
    /// Rotation as a unit quaternion `[x, y, z, w]` (nalgebra's `coords` order).
    pub rotation_xyzw: [f64; 4],
}

impl LinkPose {
    /// The identity pose.
    pub const IDENTITY: Self = Self {
        translation: [0.0; 3],
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };

    /// A pure translation.
    pub const fn from_translation(translation: [f64; 3]) -> Self {
        Self {
            translation,
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

impl Default for LinkPose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// A visual primitive in its own frame (URDF conventions).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Box centred at the origin with full side lengths `size` (metres).
    Box {
        /// Full side lengths `[x, y, z]`.
        size: [f64; 3],
    },
    /// Cylinder along the local z axis, centred at the origin.
    Cylinder {
        /// Radius (metres).
        radius: f64,
        /// Full length (metres).
        length: f64,
    },
    /// Sphere centred at the origin.
    Sphere {
        /// Radius (metres).
        radius: f64,
    },
    /// A mesh file; the recording does not embed meshes, it marks the frame with the name.
    Mesh {
        /// The mesh file name as the URDF gives it.
        name: String,
        /// Scale from the URDF.
        scale: [f64; 3],
    },
}

/// One visual of a link: a shape placed at `link_from_visual`.
#[derive(Debug, Clone, PartialEq)]
pub struct Visual {
    /// The shape.
    pub shape: Shape,
    /// Pose of the shape in the link frame (URDF `<visual><origin>`).
    pub link_from_visual: LinkPose,
}

/// One link of the robot for drawing.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkVisual {
    /// Link name (unique).
    pub name: String,
    /// Parent link name, `None` for the root; used to draw the skeleton.
    pub parent: Option<String>,
    /// Its visuals (may be empty).
    pub visuals: Vec<Visual>,
}

/// The robot's drawable geometry; link order fixes the order of [`StepSample::link_poses`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotVisual {
    /// Robot name.
    pub name: String,
    /// Links in a fixed order.
    pub links: Vec<LinkVisual>,
    /// The link whose pose is the end effector's (the trail, the target's marker); `None`:
    /// the deepest link of the tree.
    pub end_effector: Option<String>,
}

/// Severity of a [`crate::Recorder::log_event`] line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EventLevel {
    /// Something worth knowing.
    #[default]
    Info,
    /// Something unusual (a fallback, a recomputation that failed).
    Warn,
    /// A failure.
    Error,
}

impl EventLevel {
    /// rerun's level string.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Info => "INFO",
            Self::Warn => "WARN",
            Self::Error => "ERROR",
        }
    }
}

/// Everything recorded for one control step `k` at simulated time `t`.
///
/// Slices must be as long as the matching name list of [`RunMeta`] (or empty when that list
/// is empty); `link_poses` is empty or as long as [`RobotVisual::links`]. Optional scalars
/// that are `None` are not logged at this step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepSample<'a> {
    /// Step index (timeline `step`).
    pub k: u64,
    /// Simulated time in seconds (timeline `sim_time`).
    pub t: f64,
    /// Joint positions (rad or m), one per `joint_names`.
    pub q: &'a [f64],
    /// Joint errors `q - q*`, one per `joint_names`.
    pub q_err: &'a [f64],
    /// Joint velocities, one per `joint_names`.
    pub qd: &'a [f64],
    /// The active target joint positions (absolute), one per `joint_names`; empty: none.
    pub target: &'a [f64],
    /// The tracking controller's artificial steady state (absolute joint positions), one
    /// per `joint_names`; empty: none.
    pub steady_state: &'a [f64],
    /// Controller state `x`, one per `state_names`.
    pub x: &'a [f64],
    /// Applied control, one per `input_names`.
    pub u: &'a [f64],
    /// Disturbance actually applied, one per `disturbance_names`.
    pub disturbance: &'a [f64],
    /// Plant parameter values, one per `parameter_names`.
    pub parameters: &'a [f64],
    /// Cost of the plan, `phi(x_k, pi_k)`.
    pub phi: Option<f64>,
    /// Achieved decrease `phi(x_{k-1}, pi_{k-1}) - phi(x_k, pi_k)`.
    pub decrease: Option<f64>,
    /// Required decrease `mu * L(x_{k-1}, u_{k-1})`.
    pub mu_l: Option<f64>,
    /// Terminal-set level `x' P x / alpha` (inside the set when `<= 1`).
    pub terminal_level: Option<f64>,
    /// Mode word (e.g. `warm-start`), logged as text when it differs from the previous
    /// step's.
    pub mode: &'a str,
    /// Level of the mode's text line (e.g. `Warn` for a restart).
    pub mode_level: EventLevel,
    /// The mode as a number for plotting (the caller's coding, documented in its crate).
    pub mode_code: i64,
    /// Step status word (e.g. `ok`, `late`), logged as text when it differs from the
    /// previous step's; empty: not logged.
    pub status: &'a str,
    /// Level of the status's text line.
    pub status_level: EventLevel,
    /// The status as a number.
    pub status_code: i64,
    /// Controller solve time in microseconds.
    pub solve_time_us: Option<f64>,
    /// `world_from_link` per link of the robot model, in its order (empty: no 3-D update).
    pub link_poses: &'a [LinkPose],
    /// The disturbances acting at this step, drawn as arrows in 3-D (empty: none acts; the
    /// arrows of an earlier step are cleared).
    pub disturbance_arrows: &'a [Arrow],
}

/// An arrow in the world frame (metres), with a label.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrow {
    /// Where it starts.
    pub origin: [f64; 3],
    /// Its direction and length.
    pub vector: [f64; 3],
    /// Its label (e.g. `joint4 10 N m`).
    pub label: String,
}
