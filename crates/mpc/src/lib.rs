//! feasible-mpc (placeholder, being built).
