//! Fixed-size, `#[repr(C)]` messages exchanged over iceoryx2 shared memory.
//!
//! Every message is plain old data: no pointers, no heap, no `String`, so a sample is
//! written straight into the shared-memory segment and read in place by the other
//! process. Vectors are fixed arrays of [`MAX_JOINTS`] entries with a length field `n`;
//! entries at and beyond `n` are zero.
//!
//! Enumerations (the step mode, the step status) travel as plain integers (`u8`/`u32`),
//! never as Rust enums: a byte written by another process (or a crashed one) that is not
//! a valid discriminant would be undefined behaviour as an enum. The typed views
//! ([`StepMode`] by its [`StepMode::from_code`], [`StepStatus`]) are obtained by checked
//! conversion.

// The `ZeroCopySend` derive expands to an `unsafe impl` (iceoryx2 relies on the type being
// self-contained with the same layout in every process: `#[repr(C)]`, only `u8`/`u32`/
// `u64`/`f64` and arrays of them). The workspace's `unsafe_code = "deny"` does not fire
// on derive output, so no `allow` is needed here; only the test calling the trait's
// `unsafe fn type_name` opts in.

use feasible_vocab::StepMode;
use iceoryx2::prelude::ZeroCopySend;

use crate::error::MessageError;

/// Largest number of joints (or, for the paper's models, state dimension) a message carries.
pub const MAX_JOINTS: usize = 16;

/// Flags carried by [`State::flags`].
pub mod state_flags {
    /// The plant ends the run with this message; it carries no step to control.
    pub const END_OF_RUN: u32 = 1;
    /// The plant applied its safe fallback (no fresh control) during the step that led here.
    pub const FALLBACK_APPLIED: u32 = 1 << 1;
}

/// Flags carried by [`Control::flags`].
pub mod control_flags {
    /// The controller refused the state (NaN, infinite or out of range); `u` is the fallback.
    pub const STATE_REFUSED: u32 = 1;
    /// The controller failed this step and `u` is its declared fallback.
    pub const FALLBACK: u32 = 1 << 1;
    /// The controller is shutting down (Ctrl-C, error); the plant should end the run.
    pub const SHUTDOWN: u32 = 1 << 2;
}

/// The plant's state at step `seq`, published by the plant.
///
/// For a robot, `q` and `qd` are the joint positions and velocities in absolute
/// coordinates and `n` is the number of joints. For the paper's difference-equation
/// models, which have a state `x` but no position/velocity split, `x` lives in `q`
/// (`q[..n] = x`, `n` = state dimension) and `qd` is all zeros.
///
/// The recorder also wants what the plant actually applied during the step that led to
/// this state: `disturbance` (per joint / state entry) and up to [`MAX_JOINTS`] scalar
/// parameter values (`params`, `n_params` of them; their names are fixed by the scenario,
/// not sent on every step).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("feasible::State.v2")]
pub struct State {
    /// Step number `k`, starting at 0.
    pub seq: u64,
    /// Simulated time at this state (s).
    pub t: f64,
    /// Number of valid entries in `q`, `qd` and `disturbance`.
    pub n: u32,
    /// Bit set of [`state_flags`].
    pub flags: u32,
    /// Joint positions (robot) or the state `x` (paper models).
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities (robot); zero for paper models.
    pub qd: [f64; MAX_JOINTS],
    /// Disturbance applied over the previous step (N·m per joint, or the additive `p_k`).
    pub disturbance: [f64; MAX_JOINTS],
    /// Number of valid entries in `params`.
    pub n_params: u32,
    /// Explicit padding (kept zero) so the layout has no implicit holes.
    pub reserved: u32,
    /// Current values of the scenario's scheduled parameters `p(t)`.
    pub params: [f64; MAX_JOINTS],
    /// The input the plant applied over the previous step (mean over its integration
    /// steps; `n` entries). Lockstep: the control of the previous step; real time: the
    /// fresh, held or fallback input. Zero at step 0.
    pub applied: [f64; MAX_JOINTS],
}

/// The control for step `seq`, published by the controller in reply to [`State`] `seq`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("feasible::Control.v1")]
pub struct Control {
    /// The step this control is applied in: the `seq` of the state it was computed from,
    /// or that `seq + 1` when the controller computes one period ahead (`[controller]
    /// compute_delay = "one-period"`).
    pub seq: u64,
    /// Number of valid entries in `u`.
    pub n: u32,
    /// Bit set of [`control_flags`].
    pub flags: u32,
    /// The input: joint torques (N·m, absolute) or the paper model's `u`.
    pub u: [f64; MAX_JOINTS],
    /// [`StepMode::code`] of the step that produced `u`.
    pub mode: u8,
    /// Explicit padding (kept zero).
    pub reserved: [u8; 7],
}

/// Bytes of [`Diagnostics::target_reason`]: room for a controller's one-line refusal.
pub const TARGET_REASON_LEN: usize = 192;

/// Codes of [`Diagnostics::target_status`]: what the controller made of the newest target
/// request it took ([`TargetRequest`], numbered by [`Diagnostics::target_seq`]).
pub mod target_status {
    /// No target request was taken yet in this run.
    pub const NONE: u8 = 0;
    /// The controller took the target: it is the active target from this step on.
    pub const ACCEPTED: u8 = 1;
    /// The controller cannot take targets (a regulator designed around one fixed target),
    /// or refused this one; [`super::Diagnostics::target_reason`] says why.
    pub const REFUSED: u8 = 2;
    /// The request's joint count is not the robot's (the sender checks it first; a
    /// request written by anything else is checked again here).
    pub const WRONG_LENGTH: u8 = 3;
    /// The request holds a NaN or an infinite value.
    pub const NOT_FINITE: u8 = 4;
}

/// Per-step controller diagnostics, published before the [`Control`] of the same `seq`.
///
/// Besides the step's figures, every message carries the controller's answer to the newest
/// target request it took (`target_seq`, `target_status`, `target_reason`) and the active
/// target and steady state: repeated on every step, so that a sender that looks at any
/// message after the step that took its request finds the answer.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("feasible::Diagnostics.v3")]
pub struct Diagnostics {
    /// The step these diagnostics belong to.
    pub seq: u64,
    /// Cost of the accepted plan `phi(x_k, pi_k)` (NaN when there is no plan, e.g. `Local`).
    pub phi: f64,
    /// Achieved decrease `phi(x_{k-1}, pi_{k-1}) - phi(x_k, pi_k)` (NaN at step 0).
    pub decrease: f64,
    /// Required decrease `mu * L(x_{k-1}, u_{k-1})` (NaN at step 0).
    pub mu_l: f64,
    /// Terminal-set level `x' P x / alpha` of the current state (<= 1 inside `W`).
    pub terminal_level: f64,
    /// Controller computation time of this step (ns).
    pub solve_time_ns: u64,
    /// One-step model error `max_i |x_k - f(x_{k-1}, u_{k-1})|_i` of the controller's own
    /// prediction (NaN when there was none).
    pub model_error: f64,
    /// Bit set of [`StepStatus`] codes.
    pub status: u32,
    /// [`StepMode::code`] of this step.
    pub mode: u8,
    /// [`target_status`] code of the request numbered `target_seq`.
    pub target_status: u8,
    /// Explicit padding (kept zero).
    pub reserved: [u8; 2],
    /// `seq` of the newest target request the controller took (0: none yet).
    pub target_seq: u64,
    /// Number of valid entries in `target` (0 when the controller reports no target, as
    /// the regulators do).
    pub n_target: u32,
    /// Number of valid entries in `steady_state`.
    pub n_steady_state: u32,
    /// The active target joint positions (absolute).
    pub target: [f64; MAX_JOINTS],
    /// The steady state the controller steers to (absolute joint positions).
    pub steady_state: [f64; MAX_JOINTS],
    /// Why the request was refused: UTF-8, zero-padded (cut at a character boundary when
    /// longer); empty unless `target_status` is a refusal.
    pub target_reason: [u8; TARGET_REASON_LEN],
}

/// A request for a new target, written by `feasible target` on the run's target board
/// (`feasible/<run-id>/target`, key [`TARGET_REQUEST_KEY`]) and taken by the controller
/// role at its next step.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("feasible::TargetRequest.v1")]
pub struct TargetRequest {
    /// Request number: 1 for the first request of a run, one more for each after it
    /// (0: the board's initial value, no request).
    pub seq: u64,
    /// Number of valid entries in `q`.
    pub dof: u32,
    /// Explicit padding (kept zero).
    pub reserved: u32,
    /// The target joint positions (absolute, in the model's joint order).
    pub q: [f64; MAX_JOINTS],
}

/// What the controller tells senders about the targets it takes: the value of key
/// [`TARGET_INFO_KEY`] of the target board, set once when the controller creates it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("feasible::TargetInfo.v1")]
pub struct TargetInfo {
    /// Joint count of the run's robot: the length a target must have (0 for a model that
    /// is not a robot: it takes no targets).
    pub dof: u32,
    /// Explicit padding (kept zero).
    pub reserved: u32,
}

/// Key of the [`TargetRequest`] on a run's target board.
pub const TARGET_REQUEST_KEY: u64 = 0;
/// Key of the [`TargetInfo`] on a run's target board.
pub const TARGET_INFO_KEY: u64 = 1;

/// The recorder's read position: it has read states `0..states` (and, in lockstep, the
/// controls and diagnostics of the steps before them). A lockstep plant waits on it
/// before it publishes a state that would overwrite one the recorder has not read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("feasible::Recorded.v1")]
pub struct Recorded {
    /// Number of states read.
    pub states: u64,
}

/// Status bits of [`Diagnostics::status`] (several may be set; 0 means a clean step).
pub mod step_status {
    /// The cost decrease `>= mu L` was not achieved (outside `Restarted`/`Failed` it is a
    /// certificate violation).
    pub const DECREASE_NOT_MET: u32 = 1;
    /// The solver stopped on its time or iteration limit.
    pub const SOLVER_LIMIT: u32 = 1 << 1;
    /// The state was refused (NaN or out of range).
    pub const STATE_REFUSED: u32 = 1 << 2;
    /// The fallback input was applied.
    pub const FALLBACK: u32 = 1 << 3;
    /// The state is outside the declared state constraints.
    pub const STATE_VIOLATION: u32 = 1 << 4;
    /// The fast (Riccati) solver failed or its plan failed the check, and clarabel ran.
    pub const SOLVER_FALLBACK: u32 = 1 << 5;
}

/// Typed view of one [`step_status`] bit, for printing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepStatus {
    /// See [`step_status::DECREASE_NOT_MET`].
    DecreaseNotMet,
    /// See [`step_status::SOLVER_LIMIT`].
    SolverLimit,
    /// See [`step_status::STATE_REFUSED`].
    StateRefused,
    /// See [`step_status::FALLBACK`].
    Fallback,
    /// See [`step_status::STATE_VIOLATION`].
    StateViolation,
    /// See [`step_status::SOLVER_FALLBACK`].
    SolverFallback,
}

impl StepStatus {
    /// Every status, in bit order.
    pub const ALL: [StepStatus; 6] = [
        StepStatus::DecreaseNotMet,
        StepStatus::SolverLimit,
        StepStatus::StateRefused,
        StepStatus::Fallback,
        StepStatus::StateViolation,
        StepStatus::SolverFallback,
    ];

    /// The bit of this status in [`Diagnostics::status`].
    pub const fn bit(self) -> u32 {
        match self {
            StepStatus::DecreaseNotMet => step_status::DECREASE_NOT_MET,
            StepStatus::SolverLimit => step_status::SOLVER_LIMIT,
            StepStatus::StateRefused => step_status::STATE_REFUSED,
            StepStatus::Fallback => step_status::FALLBACK,
            StepStatus::StateViolation => step_status::STATE_VIOLATION,
            StepStatus::SolverFallback => step_status::SOLVER_FALLBACK,
        }
    }

    /// A short lower-case name (`decrease-not-met`, ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            StepStatus::DecreaseNotMet => "decrease-not-met",
            StepStatus::SolverLimit => "solver-limit",
            StepStatus::StateRefused => "state-refused",
            StepStatus::Fallback => "fallback",
            StepStatus::StateViolation => "state-violation",
            StepStatus::SolverFallback => "solver-fallback",
        }
    }
}

/// Copies `src` into the front of `dst`, rejecting overflow and non-finite values.
fn fill(
    message: &'static str,
    field: &'static str,
    dst: &mut [f64; MAX_JOINTS],
    src: &[f64],
) -> Result<u32, MessageError> {
    if src.len() > MAX_JOINTS {
        return Err(MessageError::TooLong {
            message,
            field,
            len: src.len(),
            max: MAX_JOINTS,
        });
    }
    for (index, (d, &s)) in dst.iter_mut().zip(src).enumerate() {
        if !s.is_finite() {
            return Err(MessageError::NotFinite {
                message,
                field,
                index,
                value: s,
            });
        }
        *d = s;
    }
    // `src.len() <= 16`, so this cannot truncate.
    Ok(src.len() as u32)
}

/// Fills one of [`State`]'s arrays that hold a value per entry of the state (`n` of
/// them, like `q`): `src` must have exactly `n` values, finite ones.
fn fill_per_entry(
    field: &'static str,
    dst: &mut [f64; MAX_JOINTS],
    src: &[f64],
    n: u32,
) -> Result<(), MessageError> {
    if src.len() != n as usize {
        return Err(MessageError::LengthMismatch {
            message: "State",
            field,
            len: src.len(),
            expected: n as usize,
        });
    }
    fill("State", field, dst, src).map(|_| ())
}

/// The first `n` entries of `values`, clamped to the array (never panics on a corrupt `n`).
fn valid(values: &[f64; MAX_JOINTS], n: u32) -> &[f64] {
    let n = (n as usize).min(MAX_JOINTS);
    values.get(..n).unwrap_or(&[])
}

impl State {
    /// An all-zero state with `seq` and `t` set (`n = 0`).
    pub const fn zeroed(seq: u64, t: f64) -> State {
        State {
            seq,
            t,
            n: 0,
            flags: 0,
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            disturbance: [0.0; MAX_JOINTS],
            n_params: 0,
            reserved: 0,
            params: [0.0; MAX_JOINTS],
            applied: [0.0; MAX_JOINTS],
        }
    }

    /// A robot state from joint positions and velocities (same length, at most [`MAX_JOINTS`],
    /// all finite).
    pub fn robot(seq: u64, t: f64, q: &[f64], qd: &[f64]) -> Result<State, MessageError> {
        if q.len() != qd.len() {
            return Err(MessageError::LengthMismatch {
                message: "State",
                field: "qd",
                len: qd.len(),
                expected: q.len(),
            });
        }
        check_finite("State", "t", std::slice::from_ref(&t))?;
        let mut s = State::zeroed(seq, t);
        s.n = fill("State", "q", &mut s.q, q)?;
        fill("State", "qd", &mut s.qd, qd)?;
        Ok(s)
    }

    /// A paper-model state: `x` is stored in `q`, `n = x.len()`, `qd` stays zero.
    pub fn model(seq: u64, t: f64, x: &[f64]) -> Result<State, MessageError> {
        check_finite("State", "t", std::slice::from_ref(&t))?;
        let mut s = State::zeroed(seq, t);
        s.n = fill("State", "q (x)", &mut s.q, x)?;
        Ok(s)
    }

    /// The end-of-run marker: the last message of a run, carrying no step to control.
    pub const fn end_of_run(seq: u64, t: f64) -> State {
        let mut s = State::zeroed(seq, t);
        s.flags = state_flags::END_OF_RUN;
        s
    }

    /// Sets the disturbance applied over the previous step (length must equal `n`).
    pub fn with_disturbance(mut self, d: &[f64]) -> Result<State, MessageError> {
        fill_per_entry("disturbance", &mut self.disturbance, d, self.n)?;
        Ok(self)
    }

    /// Sets the input applied over the previous step (length must equal `n`).
    pub fn with_applied(mut self, u: &[f64]) -> Result<State, MessageError> {
        fill_per_entry("applied", &mut self.applied, u, self.n)?;
        Ok(self)
    }

    /// Whether the plant applied its safe fallback during the step that led here.
    pub const fn fallback_applied(&self) -> bool {
        self.flags & state_flags::FALLBACK_APPLIED != 0
    }

    /// The valid entries of the input applied over the previous step.
    pub fn applied(&self) -> &[f64] {
        valid(&self.applied, self.n)
    }

    /// Sets the current scheduled parameter values (at most [`MAX_JOINTS`]).
    pub fn with_params(mut self, p: &[f64]) -> Result<State, MessageError> {
        self.n_params = fill("State", "params", &mut self.params, p)?;
        Ok(self)
    }

    /// Whether this is the end-of-run marker.
    pub const fn is_end_of_run(&self) -> bool {
        self.flags & state_flags::END_OF_RUN != 0
    }

    /// The valid joint positions (or `x` for paper models).
    pub fn q(&self) -> &[f64] {
        valid(&self.q, self.n)
    }

    /// The valid joint velocities.
    pub fn qd(&self) -> &[f64] {
        valid(&self.qd, self.n)
    }

    /// The valid disturbance entries.
    pub fn disturbance(&self) -> &[f64] {
        valid(&self.disturbance, self.n)
    }

    /// The valid parameter values.
    pub fn params(&self) -> &[f64] {
        valid(&self.params, self.n_params)
    }

    /// Checks what a receiver must check before using the state: `n` within bounds and
    /// every valid entry finite (a state from another process is untrusted input).
    pub fn validate(&self) -> Result<(), MessageError> {
        check_len("State", "n", self.n)?;
        check_len("State", "n_params", self.n_params)?;
        check_finite("State", "t", std::slice::from_ref(&self.t))?;
        check_finite("State", "q", self.q())?;
        check_finite("State", "qd", self.qd())?;
        check_finite("State", "applied", self.applied())?;
        check_finite("State", "disturbance", self.disturbance())?;
        check_finite("State", "params", self.params())
    }
}

fn check_len(message: &'static str, field: &'static str, n: u32) -> Result<(), MessageError> {
    if n as usize > MAX_JOINTS {
        return Err(MessageError::TooLong {
            message,
            field,
            len: n as usize,
            max: MAX_JOINTS,
        });
    }
    Ok(())
}

fn check_finite(
    message: &'static str,
    field: &'static str,
    values: &[f64],
) -> Result<(), MessageError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(MessageError::NotFinite {
            message,
            field,
            index,
            value: values.get(index).copied().unwrap_or(f64::NAN),
        }),
        None => Ok(()),
    }
}

impl Control {
    /// A zero control for `seq` (`n = 0`, mode `Local`, no flags).
    pub const fn zeroed(seq: u64) -> Control {
        Control {
            seq,
            n: 0,
            flags: 0,
            u: [0.0; MAX_JOINTS],
            mode: StepMode::Local.code(),
            reserved: [0; 7],
        }
    }

    /// The control `u` (at most [`MAX_JOINTS`] entries, all finite) for step `seq`.
    pub fn new(seq: u64, u: &[f64], mode: StepMode) -> Result<Control, MessageError> {
        let mut c = Control::zeroed(seq);
        c.n = fill("Control", "u", &mut c.u, u)?;
        c.mode = mode.code();
        Ok(c)
    }

    /// Adds [`control_flags`] bits.
    pub const fn with_flags(mut self, flags: u32) -> Control {
        self.flags |= flags;
        self
    }

    /// The valid inputs.
    pub fn u(&self) -> &[f64] {
        valid(&self.u, self.n)
    }

    /// The mode, or `None` if the code is unknown.
    pub const fn mode(&self) -> Option<StepMode> {
        StepMode::from_code(self.mode)
    }

    /// Whether the controller asked to end the run.
    pub const fn is_shutdown(&self) -> bool {
        self.flags & control_flags::SHUTDOWN != 0
    }

    /// Checks `n`, the mode code and that every valid entry is finite.
    pub fn validate(&self) -> Result<(), MessageError> {
        check_len("Control", "n", self.n)?;
        if self.mode().is_none() {
            return Err(MessageError::BadCode {
                message: "Control",
                field: "mode",
                code: u32::from(self.mode),
            });
        }
        check_finite("Control", "u", self.u())
    }
}

impl Diagnostics {
    /// Diagnostics with every figure NaN/zero for `seq` (mode `Local`).
    pub const fn empty(seq: u64) -> Diagnostics {
        Diagnostics {
            seq,
            phi: f64::NAN,
            decrease: f64::NAN,
            mu_l: f64::NAN,
            terminal_level: f64::NAN,
            solve_time_ns: 0,
            model_error: f64::NAN,
            status: 0,
            mode: StepMode::Local.code(),
            target_status: target_status::NONE,
            reserved: [0; 2],
            target_seq: 0,
            n_target: 0,
            n_steady_state: 0,
            target: [0.0; MAX_JOINTS],
            steady_state: [0.0; MAX_JOINTS],
            target_reason: [0; TARGET_REASON_LEN],
        }
    }

    /// Sets the active target and steady state (each at most [`MAX_JOINTS`] entries, all
    /// finite; empty when the controller reports none). No allocation.
    pub fn with_target(
        mut self,
        target: &[f64],
        steady_state: &[f64],
    ) -> Result<Diagnostics, MessageError> {
        self.n_target = fill("Diagnostics", "target", &mut self.target, target)?;
        self.n_steady_state = fill(
            "Diagnostics",
            "steady_state",
            &mut self.steady_state,
            steady_state,
        )?;
        Ok(self)
    }

    /// The valid entries of the active target (empty when none is reported).
    pub fn target(&self) -> &[f64] {
        valid(&self.target, self.n_target)
    }

    /// The valid entries of the steady state (empty when none is reported).
    pub fn steady_state(&self) -> &[f64] {
        valid(&self.steady_state, self.n_steady_state)
    }

    /// The refusal reason as text (up to the first zero byte; a corrupt byte sequence
    /// gives its valid prefix).
    pub fn target_reason(&self) -> &str {
        reason_text(&self.target_reason)
    }

    /// The mode, or `None` if the code is unknown.
    pub const fn mode(&self) -> Option<StepMode> {
        StepMode::from_code(self.mode)
    }

    /// Whether the given status bit is set.
    pub const fn has(&self, status: StepStatus) -> bool {
        self.status & status.bit() != 0
    }
}

/// The text of a zero-padded UTF-8 reason buffer (see [`write_reason`]), up to its first
/// zero byte; a corrupt byte sequence gives its valid prefix.
pub fn reason_text(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    let bytes = bytes.get(..end).unwrap_or(&[]);
    match std::str::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => std::str::from_utf8(bytes.get(..e.valid_up_to()).unwrap_or(&[])).unwrap_or(""),
    }
}

/// Writes `text` into `dst` (zero-padded), cut at a character boundary when it does not
/// fit. Formatting into the fixed buffer does not allocate.
pub fn write_reason(dst: &mut [u8; TARGET_REASON_LEN], text: std::fmt::Arguments<'_>) {
    struct Cut<'a> {
        buf: &'a mut [u8],
        len: usize,
    }
    impl std::fmt::Write for Cut<'_> {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            for c in s.chars() {
                let mut utf8 = [0u8; 4];
                let piece = c.encode_utf8(&mut utf8).as_bytes();
                let end = self.len + piece.len();
                let Some(slot) = self.buf.get_mut(self.len..end) else {
                    return Err(std::fmt::Error); // full: the rest is cut off
                };
                slot.copy_from_slice(piece);
                self.len = end;
            }
            Ok(())
        }
    }
    dst.fill(0);
    let mut w = Cut { buf: dst, len: 0 };
    let _ = std::fmt::write(&mut w, text);
}

impl TargetRequest {
    /// The board's initial value: no request.
    pub const fn none() -> TargetRequest {
        TargetRequest {
            seq: 0,
            dof: 0,
            reserved: 0,
            q: [0.0; MAX_JOINTS],
        }
    }

    /// Request number `seq` for the target `q` (at most [`MAX_JOINTS`] entries, all finite).
    pub fn new(seq: u64, q: &[f64]) -> Result<TargetRequest, MessageError> {
        let mut r = TargetRequest::none();
        r.seq = seq;
        r.dof = fill("TargetRequest", "q", &mut r.q, q)?;
        Ok(r)
    }

    /// The valid entries of `q` (clamped to the array: never panics on a corrupt `dof`).
    pub fn q(&self) -> &[f64] {
        valid(&self.q, self.dof)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_fixed_and_hole_free() {
        // Sizes computed by hand from the field list; a change here breaks the wire format
        // (bump the type name's `.vN` when that is intended).
        // State: 8 + 8 + 4 + 4 + 3*16*8 + 4 + 4 + 16*8 + 16*8 = 672.
        assert_eq!(size_of::<State>(), 672);
        // Control: 8 + 4 + 4 + 16*8 + 1 + 7 = 152.
        assert_eq!(size_of::<Control>(), 152);
        // Diagnostics: 8 + 4*8 + 8 + 4 + 1 + 1 + 2 = 56, then the target's answer and
        // arrays: 8 + 4 + 4 + 2*16*8 + 192 = 464, the model error 8, in all 528.
        assert_eq!(size_of::<Diagnostics>(), 528);
        // TargetRequest: 8 + 4 + 4 + 16*8 = 144; TargetInfo: 8.
        assert_eq!(size_of::<TargetRequest>(), 144);
        assert_eq!(size_of::<TargetInfo>(), 8);
        assert_eq!(align_of::<State>(), 8);
    }

    // `type_name` is an `unsafe fn` only by trait contract; calling it reads a constant.
    #[allow(unsafe_code)]
    #[test]
    fn type_names_are_explicit() {
        let names = unsafe {
            [
                <State as ZeroCopySend>::type_name(),
                <Control as ZeroCopySend>::type_name(),
                <Diagnostics as ZeroCopySend>::type_name(),
            ]
        };
        assert_eq!(
            names,
            [
                "feasible::State.v2",
                "feasible::Control.v1",
                "feasible::Diagnostics.v3"
            ]
        );
    }

    #[test]
    fn robot_state_round_trips_slices() {
        let s = State::robot(3, 0.25, &[1.0, -2.0], &[0.5, 0.0]).unwrap();
        assert_eq!(s.n, 2);
        assert_eq!(s.q(), &[1.0, -2.0]);
        assert_eq!(s.qd(), &[0.5, 0.0]);
        assert_eq!(s.q[2..], [0.0; 14]);
        let s = s.with_disturbance(&[0.1, 0.2]).unwrap();
        assert_eq!(s.disturbance(), &[0.1, 0.2]);
        let s = s.with_params(&[2.5]).unwrap();
        assert_eq!(s.params(), &[2.5]);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn overflow_nan_and_mismatch_are_errors() {
        let long = [0.0; MAX_JOINTS + 1];
        assert!(matches!(
            State::model(0, 0.0, &long),
            Err(MessageError::TooLong { len: 17, .. })
        ));
        let e = State::robot(0, 0.0, &[0.0, f64::NAN], &[0.0, 0.0]).unwrap_err();
        assert!(matches!(e, MessageError::NotFinite { index: 1, .. }));
        assert!(e.to_string().contains("State.q[1]"), "{e}");
        assert!(matches!(
            State::robot(0, 0.0, &[0.0], &[0.0, 0.0]),
            Err(MessageError::LengthMismatch { .. })
        ));
        assert!(Control::new(0, &[f64::INFINITY], StepMode::Local).is_err());
        assert!(
            State::model(0, 0.0, &[1.0])
                .unwrap()
                .with_disturbance(&[1.0, 2.0])
                .is_err()
        );
    }

    #[test]
    fn corrupt_messages_are_caught_by_validate_without_panicking() {
        let mut s = State::model(0, 0.0, &[1.0]).unwrap();
        s.n = 99;
        assert_eq!(s.q().len(), MAX_JOINTS);
        assert!(s.validate().is_err());
        let mut c = Control::new(1, &[0.5], StepMode::WarmStart).unwrap();
        assert_eq!(c.mode(), Some(StepMode::WarmStart));
        c.mode = 200;
        assert!(matches!(
            c.validate(),
            Err(MessageError::BadCode { code: 200, .. })
        ));
    }

    #[test]
    fn diagnostics_carry_target_arrays_and_a_cut_reason() {
        let d = Diagnostics::empty(4)
            .with_target(&[0.1, 0.2, 0.3], &[0.1, 0.2, 0.25])
            .unwrap();
        assert_eq!(d.target(), &[0.1, 0.2, 0.3]);
        assert_eq!(d.steady_state(), &[0.1, 0.2, 0.25]);
        assert!(Diagnostics::empty(0).target().is_empty());
        assert!(Diagnostics::empty(0).with_target(&[f64::NAN], &[]).is_err());
        let mut d = Diagnostics::empty(0);
        write_reason(&mut d.target_reason, format_args!("cannot track: {}", 7));
        assert_eq!(d.target_reason(), "cannot track: 7");
        // Too long: cut at a character boundary, never mid-character.
        let long = "\u{e9}".repeat(TARGET_REASON_LEN);
        write_reason(&mut d.target_reason, format_args!("x{long}"));
        assert_eq!(d.target_reason().len(), TARGET_REASON_LEN - 1);
        assert!(d.target_reason()[1..].chars().all(|c| c == '\u{e9}'));
        write_reason(&mut d.target_reason, format_args!("x"));
        assert_eq!(d.target_reason(), "x");
        d.target_reason[1] = 0xff;
        assert_eq!(d.target_reason(), "x");
    }

    #[test]
    fn target_requests_are_checked() {
        let r = TargetRequest::new(3, &[0.5, -0.5]).unwrap();
        assert_eq!((r.seq, r.q()), (3, &[0.5, -0.5][..]));
        assert!(TargetRequest::new(1, &[0.0, f64::INFINITY]).is_err());
        assert!(TargetRequest::new(1, &[0.0; MAX_JOINTS + 1]).is_err());
        let mut r = r;
        r.dof = 1000;
        assert_eq!(r.q().len(), MAX_JOINTS);
    }

    #[test]
    fn mode_codes_are_the_layout_and_status_bits_distinct() {
        // Six modes, codes 0..=5 (`missing` = 5 is the recorder's); 6 is unknown. The codes
        // are part of the shared-memory layout: renumbering them breaks mixed versions.
        let codes: Vec<u8> = StepMode::ALL.iter().map(|m| m.code()).collect();
        assert_eq!(codes, [0, 1, 2, 3, 4, 5]);
        assert_eq!(StepMode::from_code(6), None);
        let bits: u32 = StepStatus::ALL.iter().map(|s| s.bit()).sum();
        assert_eq!(bits, 0b11_1111);
    }
}
