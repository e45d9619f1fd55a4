//! The binaries' logger. The workspace's library crates report what they cannot return
//! (a failure on a background thread, say) through the `log` facade; both binaries install
//! this logger first thing, which prints the message of each warning or error from the
//! workspace's own crates on stderr, bare (no level, time or target: the messages carry
//! their crate's prefix). Records of dependencies that use `log` are dropped, as they
//! were before any logger was installed.

use log::{Level, LevelFilter, Log, Metadata, Record};

struct Stderr;

impl Log for Stderr {
    fn enabled(&self, metadata: &Metadata<'_>) -> bool {
        metadata.level() <= Level::Warn && metadata.target().starts_with("feasible")
    }

    fn log(&self, record: &Record<'_>) {
        if self.enabled(record.metadata()) {
            eprintln!("{}", record.args());
        }
    }

    fn flush(&self) {}
}

static LOGGER: Stderr = Stderr;

/// Installs the stderr logger (once; a second call, or another logger already set, leaves
/// the first in place).
pub fn init() {
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(LevelFilter::Warn);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metadata(level: Level, target: &str) -> Metadata<'_> {
        Metadata::builder().level(level).target(target).build()
    }

    #[test]
    fn prints_the_workspaces_warnings_and_errors_only() {
        assert!(Stderr.enabled(&metadata(Level::Warn, "feasible_ipc::liveness")));
        assert!(Stderr.enabled(&metadata(Level::Error, "feasible")));
        assert!(!Stderr.enabled(&metadata(Level::Info, "feasible_ipc::liveness")));
        assert!(!Stderr.enabled(&metadata(Level::Warn, "iceoryx2::node")));
    }
}
