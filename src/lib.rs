//! The `feasible` application: command-line parsing and role wiring. Thin by design.
