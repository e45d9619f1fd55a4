//! Watching the role processes of a run: spawning them, polling their exit status,
//! forwarding SIGINT/SIGTERM, killing what outlives its grace period.
//!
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

use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// How long the roles get, after a SIGINT/SIGTERM was forwarded to them, to finish the
/// recording and the summary and exit before they are killed.
const INTERRUPT_GRACE: Duration = Duration::from_secs(3);

/// The environment variable that tells a role the supervisor's pid: a role whose parent
/// is gone (it was SIGKILLed) stops on its own (see [`die_with_parent`]).
pub const SUPERVISOR_PID_ENV: &str = "FEASIBLE_SUPERVISOR_PID";

/// The termination signal a supervisor received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interrupt {
    /// SIGINT (Ctrl-C).
    Int,
    /// SIGTERM (`kill`, `timeout`, `docker stop`, systemd, Kubernetes).
    Term,
}

impl Interrupt {
    /// The signal's name.
    pub fn name(self) -> &'static str {
        match self {
            Interrupt::Int => "SIGINT",
            Interrupt::Term => "SIGTERM",
        }
    }

    /// The exit code: 128 + the signal's number, as a shell reports a process it ended.
    pub const fn exit_code(self) -> u8 {
        match self {
            Interrupt::Int => 128 + 2,
            Interrupt::Term => 128 + 15,
        }
    }

    fn signal(self) -> Signal {
        match self {
            Interrupt::Int => Signal::SIGINT,
            Interrupt::Term => Signal::SIGTERM,
        }
    }
}

/// A termination signal latched since the last call (iceoryx2's handler, installed by the
/// caller), if any.
pub fn take_interrupt() -> Option<Interrupt> {
    match SignalHandler::last_signal() {
        Some(NonFatalFetchableSignal::Interrupt) => Some(Interrupt::Int),
        Some(NonFatalFetchableSignal::Terminate) => Some(Interrupt::Term),
        _ => None,
    }
}

/// In a role process: asks the kernel for SIGTERM when the supervisor dies (a SIGKILLed
/// or crashed supervisor would otherwise leave the roles running to the end), and stops
/// at once if it died before this call. The role latches SIGTERM like any other
/// (iceoryx2's handler), so it finishes its files and exits through its bounded waits.
pub fn die_with_parent() {
    let Some(expected) = std::env::var(SUPERVISOR_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<i32>().ok())
    else {
        return; // started by hand (a controller restarted by a user): no supervisor
    };
    if nix::sys::prctl::set_pdeathsig(Signal::SIGTERM).is_ok()
        && nix::unistd::getppid() != Pid::from_raw(expected)
    {
        // The parent died between fork and prctl: nobody will send the signal.
        let _ = kill(nix::unistd::getpid(), Signal::SIGTERM);
    }
}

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

/// In a role process started by a supervisor: whether that supervisor is gone (the role
/// was re-parented). Its hand-over files then have no reader and are removed.
pub fn supervisor_gone() -> bool {
    std::env::var(SUPERVISOR_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<i32>().ok())
        .is_some_and(|pid| nix::unistd::getppid() != Pid::from_raw(pid))
}

/// Spawns `command` as the role `name` (told the supervisor's pid, see
/// [`die_with_parent`]).
pub fn spawn(name: &'static str, mut command: Command) -> std::io::Result<RoleProcess> {
    command.env(SUPERVISOR_PID_ENV, std::process::id().to_string());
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
///
/// A SIGINT or SIGTERM to the supervisor (latched by iceoryx2's handler, which the caller
/// installs) is forwarded to every running role, which then finishes its files and exits;
/// what is still running after [`INTERRUPT_GRACE`] is killed. The signal is returned.
pub fn wait_all(
    mut roles: Vec<RoleProcess>,
    overall: Duration,
    grace: &dyn Fn(&str) -> Duration,
    restart: &mut dyn FnMut(&str) -> Option<Command>,
) -> (Vec<RoleOutcome>, Option<Interrupt>) {
    let start = Instant::now();
    let mut first_failure: Option<(Instant, Duration)> = None;
    let mut interrupt: Option<(Interrupt, Instant)> = None;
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
        if interrupt.is_none()
            && let Some(signal) = take_interrupt()
        {
            interrupt = Some((signal, Instant::now()));
            for role in roles.iter().filter(|r| r.status.is_none()) {
                if let Ok(pid) = i32::try_from(role.child.id()) {
                    let _ = kill(Pid::from_raw(pid), signal.signal());
                }
            }
        }
        let past_grace = first_failure.is_some_and(|(t, g)| t.elapsed() > g)
            || interrupt.is_some_and(|(_, t)| t.elapsed() > INTERRUPT_GRACE);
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
    let outcomes = roles
        .into_iter()
        .zip(killed)
        .zip(replaced)
        .map(|((role, killed), replaced)| RoleOutcome {
            name: role.name,
            code: role.status.and_then(|s| s.code()),
            killed,
            replaced,
        })
        .collect();
    // A signal that came as the last role exited was not forwarded, but it still counts.
    let signal = interrupt.map(|(s, _)| s).or_else(take_interrupt);
    (outcomes, signal)
}
