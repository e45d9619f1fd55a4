//! feasible-ipc (placeholder, being built).
