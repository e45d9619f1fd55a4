//! The fault tests of the feasible application: real `sim-loop` runs whose role processes
//! are killed or restarted, most of them in real time. One binary, a module per topic
//! (every extra test binary is another link of the big dependencies on a 2-core machine),
//! kept apart from `it` so that no other test shares the machine with their deadlines.
//!
//! Each module was a binary of its own, and cargo runs test binaries one after another:
//! a module's runs shared the machine with each other only. [`turn`] keeps that: the
//! tests of one module still run side by side, a test of another module waits until
//! they are all done.

use std::sync::{Condvar, Mutex, PoisonError};

#[path = "../common/mod.rs"]
mod common;

mod kill_controller;
mod realtime_faults;
mod restart_controller;

/// Which module's runs have the machine, and how many of them are under way.
struct Gate {
    holder: Option<&'static str>,
    running: usize,
}

static GATE: Mutex<Gate> = Mutex::new(Gate {
    holder: None,
    running: 0,
});
static FREED: Condvar = Condvar::new();

/// A test's share of the machine; dropping it (also when the test panics) lets the next
/// module in once its module's last test is done.
#[must_use]
pub struct Turn;

/// Waits until no test of a module other than `module` is running, then runs beside the
/// tests of `module` (pass `module_path!()`).
pub fn turn(module: &'static str) -> Turn {
    // A test that panics never holds the lock (it is taken only here and in `drop`), so
    // a poisoned lock still holds a consistent gate.
    let mut gate = GATE.lock().unwrap_or_else(PoisonError::into_inner);
    while gate.holder.is_some_and(|h| h != module) {
        gate = FREED.wait(gate).unwrap_or_else(PoisonError::into_inner);
    }
    gate.holder = Some(module);
    gate.running += 1;
    Turn
}

impl Drop for Turn {
    fn drop(&mut self) {
        let mut gate = GATE.lock().unwrap_or_else(PoisonError::into_inner);
        gate.running -= 1;
        if gate.running == 0 {
            gate.holder = None;
            FREED.notify_all();
        }
    }
}
