//! The integration tests of feasible-plot, one binary (each file a module): every extra test
//! binary is another link on a 2-core machine.

mod figures;
mod recording;
