//! feasible-record (placeholder, being built).
