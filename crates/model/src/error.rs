//! Errors: [`UrdfError`] for a description that cannot become a [`crate::Robot`],
//! [`ModelError`] for ill-posed requests on a valid robot (unknown names, wrong
//! vector lengths, invalid parameters).

use thiserror::Error;

/// A URDF document that cannot be turned into a [`crate::Robot`].
///
/// The message names the file (or `<string>`), the line of the offending element
/// when known, the element and the fault, e.g.
/// `arm.urdf:42: joint 'elbow': revolute joint has no <limit> (...)`.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{source_name}{}: {kind}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct UrdfError {
    /// The file path, or `<string>` for [`crate::Robot::from_urdf_str`].
    pub source_name: String,
    /// 1-based line of the offending element, when known.
    pub line: Option<usize>,
    /// What is wrong (boxed: keeps `Result<Robot, UrdfError>` small).
    pub kind: Box<UrdfErrorKind>,
}

impl UrdfError {
    /// The fault, for matching on a specific case.
    pub fn kind(&self) -> &UrdfErrorKind {
        &self.kind
    }
}

/// The specific fault in a URDF document.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum UrdfErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {message}")]
    Io {
        /// The operating system's message.
        message: String,
    },
    /// The text is not well-formed XML.
    #[error("malformed XML: {message}")]
    Xml {
        /// The XML parser's message.
        message: String,
    },
    /// The document's root element is not `<robot>`.
    #[error("the root element is <{found}>, expected <robot>")]
    NotARobot {
        /// The name of the root element found.
        found: String,
    },
    /// The XML nests deeper than any URDF does.
    #[error("elements nest deeper than {limit} levels; not a URDF")]
    TooDeep {
        /// The nesting limit.
        limit: usize,
    },
    /// The robot has no `<link>`.
    #[error("<robot> has no <link>")]
    NoLinks,
    /// A required attribute is missing.
    #[error("{element}: attribute '{attribute}' is missing")]
    MissingAttribute {
        /// The element, e.g. `joint 'elbow' <limit>`.
        element: String,
        /// The attribute name.
        attribute: String,
    },
    /// A required child element is missing.
    #[error("{element}: child element <{child}> is missing")]
    MissingElement {
        /// The element, e.g. `link 'forearm' <inertial>`.
        element: String,
        /// The missing child's tag.
        child: String,
    },
    /// A number could not be parsed, or has the wrong count of components.
    #[error("{element}: attribute '{attribute}' = \"{value}\" is not {expected}")]
    InvalidNumber {
        /// The element.
        element: String,
        /// The attribute name.
        attribute: String,
        /// The text found.
        value: String,
        /// What was expected, e.g. `three numbers`.
        expected: String,
    },
    /// A number is NaN or infinite where a finite value is required.
    #[error("{element}: attribute '{attribute}' = \"{value}\" is not finite (NaN or infinity)")]
    NonFinite {
        /// The element.
        element: String,
        /// The attribute name.
        attribute: String,
        /// The text found.
        value: String,
    },
    /// Two links share a name.
    #[error("link '{link}' is defined twice")]
    DuplicateLink {
        /// The name.
        link: String,
    },
    /// Two joints share a name.
    #[error("joint '{joint}' is defined twice")]
    DuplicateJoint {
        /// The name.
        joint: String,
    },
    /// The `type` of a joint is not a URDF joint type.
    #[error(
        "joint '{joint}': unknown type \"{found}\" (expected revolute, continuous, prismatic or fixed)"
    )]
    UnknownJointType {
        /// The joint.
        joint: String,
        /// The type text.
        found: String,
    },
    /// Floating, planar or spherical joints are valid URDF but not supported here.
    #[error(
        "joint '{joint}': type \"{found}\" is not supported (only revolute, continuous, prismatic and fixed; the base is fixed to the world)"
    )]
    UnsupportedJointType {
        /// The joint.
        joint: String,
        /// The type text.
        found: String,
    },
    /// A joint names a parent or child link that does not exist.
    #[error("joint '{joint}': {role} link '{link}' does not exist")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link's name.
        link: String,
    },
    /// A joint whose parent and child are the same link.
    #[error("joint '{joint}': parent and child are the same link '{link}'")]
    SelfLoop {
        /// The joint.
        joint: String,
        /// The link.
        link: String,
    },
    /// A link is the child of more than one joint.
    #[error(
        "link '{link}' is the child of several joints ('{first}' and '{second}'); a URDF is a tree"
    )]
    MultipleParents {
        /// The link.
        link: String,
        /// The first joint.
        first: String,
        /// The second joint.
        second: String,
    },
    /// The joints form a closed loop.
    #[error("the joints form a cycle through link '{link}'; a URDF is a tree")]
    Cycle {
        /// A link on the cycle.
        link: String,
    },
    /// More than one link has no parent joint.
    #[error("several root links ({}); a URDF has exactly one", roots.join(", "))]
    MultipleRoots {
        /// The parentless links.
        roots: Vec<String>,
    },
    /// A link has negative mass, or zero mass with a non-zero inertia.
    #[error(
        "link '{link}': mass {mass} is invalid (must be positive, or zero with a zero inertia)"
    )]
    InvalidMass {
        /// The link.
        link: String,
        /// The mass.
        mass: f64,
    },
    /// A body moved by a joint has no mass (after fixed children are merged).
    #[error(
        "joint '{joint}' moves link '{link}' whose total mass (with fixed children) is {mass}; a moving body needs positive mass"
    )]
    MasslessMovingBody {
        /// The joint.
        joint: String,
        /// Its child link.
        link: String,
        /// The total mass.
        mass: f64,
    },
    /// The inertia tensor has a negative principal moment (beyond rounding). Zero moments
    /// are accepted: a point mass, or a frame link with a zero tensor, is physical.
    #[error(
        "link '{link}': inertia tensor has a negative principal moment (principal moments \
         {moments:?}); a physical inertia is positive semi-definite"
    )]
    InertiaNegativeMoment {
        /// The link.
        link: String,
        /// Principal moments, ascending.
        moments: [f64; 3],
    },
    /// The principal moments violate `I1 + I2 >= I3`.
    #[error(
        "link '{link}': inertia tensor breaks the triangle inequality (principal moments {moments:?})"
    )]
    InertiaTriangleInequality {
        /// The link.
        link: String,
        /// Principal moments, ascending.
        moments: [f64; 3],
    },
    /// A revolute or prismatic joint lacks `<limit>`.
    #[error(
        "joint '{joint}': {joint_type} joint has no <limit> (lower, upper, effort and velocity are required)"
    )]
    MissingLimit {
        /// The joint.
        joint: String,
        /// `revolute` or `prismatic`.
        joint_type: &'static str,
    },
    /// Joint limits are inconsistent.
    #[error("joint '{joint}' <limit>: {fault}")]
    InvalidLimit {
        /// The joint.
        joint: String,
        /// What is wrong, e.g. `lower 1 > upper 0`.
        fault: String,
    },
    /// A moving joint's axis is zero.
    #[error("joint '{joint}': <axis> is the zero vector")]
    ZeroAxis {
        /// The joint.
        joint: String,
    },
    /// A negative damping or friction.
    #[error("joint '{joint}' <dynamics>: {attribute} = {value} is negative")]
    NegativeDynamics {
        /// The joint.
        joint: String,
        /// `damping` or `friction`.
        attribute: &'static str,
        /// The value.
        value: f64,
    },
    /// A mimic joint names a leader that does not exist.
    #[error("joint '{joint}' <mimic>: leader joint '{leader}' does not exist")]
    MimicLeaderMissing {
        /// The follower.
        joint: String,
        /// The missing leader.
        leader: String,
    },
    /// A mimic joint follows a fixed joint, or itself.
    #[error("joint '{joint}' <mimic>: leader joint '{leader}' {fault}")]
    InvalidMimic {
        /// The follower.
        joint: String,
        /// The leader.
        leader: String,
        /// What is wrong.
        fault: &'static str,
    },
    /// Mimic joints follow each other in a loop.
    #[error("joint '{joint}' <mimic>: mimic relations form a loop")]
    MimicCycle {
        /// A joint on the loop.
        joint: String,
    },
    /// A geometry with a non-positive or missing size.
    #[error("{element}: {fault}")]
    InvalidGeometry {
        /// The element.
        element: String,
        /// What is wrong.
        fault: String,
    },
    /// urdf-rs rejected the document for a reason not caught above.
    #[error("urdf-rs: {message}")]
    Parse {
        /// urdf-rs's message.
        message: String,
    },
}

impl From<UrdfError> for ModelError {
    fn from(e: UrdfError) -> Self {
        ModelError::Urdf(Box::new(e))
    }
}

/// An ill-posed request on a valid robot: unknown names, wrong lengths, invalid
/// parameter values, or a numerically singular model.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The URDF itself is invalid (e.g. a lock left a moving body massless).
    #[error(transparent)]
    Urdf(Box<UrdfError>),
    /// No joint of that name.
    #[error("{context}: no joint named '{name}' (joints: {})", known.join(", "))]
    UnknownJoint {
        /// Where the name came from, e.g. `lock`.
        context: &'static str,
        /// The name.
        name: String,
        /// The joints that exist.
        known: Vec<String>,
    },
    /// No link of that name.
    #[error("{context}: no link named '{name}'")]
    UnknownLink {
        /// Where the name came from, e.g. `payload`.
        context: &'static str,
        /// The name.
        name: String,
    },
    /// A lock request that cannot be honoured.
    #[error("lock '{joint}': {fault}")]
    InvalidLock {
        /// The joint.
        joint: String,
        /// What is wrong.
        fault: String,
    },
    /// A parameter value out of its domain.
    #[error("parameter {field}: {value} is invalid ({fault})")]
    InvalidParameter {
        /// The field, e.g. `payload.mass`.
        field: String,
        /// The value.
        value: f64,
        /// What is required.
        fault: &'static str,
    },
    /// A slice or matrix of the wrong size.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        /// The argument, e.g. `q`.
        what: &'static str,
        /// The expected length.
        expected: usize,
        /// The given length.
        got: usize,
    },
    /// The mass matrix (or another matrix that must be) is not positive definite.
    #[error("{what} is not positive definite (pivot {pivot} = {value})")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// The failing pivot index.
        pivot: usize,
        /// Its value.
        value: f64,
    },
    /// A numeric routine failed (singular Padé denominator, non-finite input).
    #[error("{what}: {fault}")]
    Numerical {
        /// The routine.
        what: &'static str,
        /// What happened.
        fault: String,
    },
}
