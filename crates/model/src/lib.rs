//! feasible-model (placeholder, being built).
