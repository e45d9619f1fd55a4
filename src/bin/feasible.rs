//! `feasible`: inspect robots, compute terminal sets, check scenarios.
fn main() {
    println!("feasible: commands are being built");
}
