//! Launching the three roles of a run as separate OS processes and watching them: the
//! code is the runner's (`feasible_runner::supervisor`); these are its names in the
//! application, for `sim-loop`'s roles and `feasible campaign`'s signal handling.

pub use feasible_runner::supervisor::watch::{
    Interrupt, RoleOutcome, RoleProcess, SUPERVISOR_PID_ENV, die_with_parent, spawn,
    supervisor_gone, take_interrupt, wait_all,
};

// A signal's exit code is the shell's convention in the runner and the application's
// documented code here: the two must agree.
const _: () = assert!(
    Interrupt::Int.exit_code() == crate::exit::INTERRUPTED_SIGINT
        && Interrupt::Term.exit_code() == crate::exit::INTERRUPTED_SIGTERM
);
