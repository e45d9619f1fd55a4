//! Launching the three roles of a run as separate OS processes and watching them.
//!
//! `sim-loop` re-executes itself once per role (`--role plant|controller|recorder`).
//! The supervisor never sits on the control path: it only polls the children's exit
//! status, so a role that dies is noticed, the others are given a bounded grace
//! period to notice the lost peer themselves (they have their own bounded IPC
//! timeouts), and anything still running after that is killed. Nothing here can hang.
//!
//! A role that fails may instead be replaced (`restart`: `sim-loop --restart-controller
//! N` restarts a crashed controller of a real-time run, which then joins the run through
//! a new ring generation, see `feasible-ipc`); the failed process is then reported as
//! `replaced`, and the replacement is watched like the others.

use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// One launched role.
pub struct RoleProcess {
    /// Role name, for messages (`plant`, `controller`, `recorder`).
    pub name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
}

/// How a supervised run ended, per role.
#[derive(Debug, Clone)]
pub struct RoleOutcome {
    /// Role name.
    pub name: &'static str,
    /// Exit code, or `None` when the process was ended by a signal.
    pub code: Option<i32>,
    /// Whether the supervisor had to kill it.
    pub killed: bool,
    /// Whether it failed and was replaced by a restarted process of the same role.
    pub replaced: bool,
}

impl RoleOutcome {
    /// True when the role exited with status 0 on its own.
    pub fn success(&self) -> bool {
        self.code == Some(0) && !self.killed
    }
}

/// Spawns `command` as the role `name`.
pub fn spawn(name: &'static str, mut command: Command) -> std::io::Result<RoleProcess> {
    let child = command.spawn()?;
    Ok(RoleProcess {
        name,
        child,
        status: None,
    })
}

/// Waits for every role to exit.
///
/// * `overall` bounds the whole run (a scenario's simulated duration turned into a
///   generous wall-clock limit by the caller);
/// * `grace(name)` is how long the survivors get, once the role `name` has failed first,
///   to notice the lost peer (or finish without it) and exit by themselves before they
///   are killed;
/// * `restart(name)` is asked, when the role `name` fails, for the command of a
///   replacement; `Some` starts it (the failed one is reported `replaced` and does not
///   count as the first failure), `None` lets the failure stand.
pub fn wait_all(
    mut roles: Vec<RoleProcess>,
    overall: Duration,
    grace: &dyn Fn(&str) -> Duration,
    restart: &mut dyn FnMut(&str) -> Option<Command>,
) -> Vec<RoleOutcome> {
    let start = Instant::now();
    let mut first_failure: Option<(Instant, Duration)> = None;
    let mut killed = vec![false; roles.len()];
    let mut replaced = vec![false; roles.len()];
    loop {
        let mut running = 0;
        let mut started: Vec<RoleProcess> = Vec::new();
        for (i, role) in roles.iter_mut().enumerate() {
            if role.status.is_none() {
                match role.child.try_wait() {
                    Ok(Some(status)) => {
                        role.status = Some(status);
                        if status.success() {
                            continue;
                        }
                        let replacement = if first_failure.is_none() {
                            restart(role.name).and_then(|cmd| match spawn(role.name, cmd) {
                                Ok(r) => Some(r),
                                Err(e) => {
                                    eprintln!("sim-loop: cannot restart the {}: {e}", role.name);
                                    None
                                }
                            })
                        } else {
                            None
                        };
                        match replacement {
                            Some(r) => {
                                replaced[i] = true;
                                started.push(r);
                                running += 1;
                            }
                            None if first_failure.is_none() => {
                                first_failure = Some((Instant::now(), grace(role.name)));
                            }
                            None => {}
                        }
                    }
                    Ok(None) => running += 1,
                    Err(_) => {
                        // The child cannot be queried: treat it as gone.
                        first_failure.get_or_insert_with(|| (Instant::now(), grace(role.name)));
                    }
                }
            }
        }
        for r in started {
            roles.push(r);
            killed.push(false);
            replaced.push(false);
        }
        if running == 0 {
            break;
        }
        let past_grace = first_failure.is_some_and(|(t, g)| t.elapsed() > g);
        if past_grace || start.elapsed() > overall {
            for (i, role) in roles.iter_mut().enumerate() {
                if role.status.is_none() {
                    let _ = role.child.kill();
                    role.status = role.child.wait().ok();
                    killed[i] = true;
                }
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    roles
        .into_iter()
        .zip(killed)
        .zip(replaced)
        .map(|((role, killed), replaced)| RoleOutcome {
            name: role.name,
            code: role.status.and_then(|s| s.code()),
            killed,
            replaced,
        })
        .collect()
}
