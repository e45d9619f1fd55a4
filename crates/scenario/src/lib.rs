//! feasible-scenario (placeholder, being built).
