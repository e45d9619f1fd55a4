//! `sim-loop`: run a scenario closed loop.
fn main() {
    println!("sim-loop: the closed loop is being built");
}
