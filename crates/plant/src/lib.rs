//! feasible-plant (placeholder, being built).
