//! `cargo run -p feasible-scenario --example check_files -- FILE...`: validate scenario
//! files and print each result (what `feasible check` will print).

fn main() {
    let paths: Vec<std::path::PathBuf> = std::env::args_os().skip(1).map(Into::into).collect();
    let mut bad = 0;
    for (path, result) in feasible_scenario::check(&paths) {
        match result {
            Ok(s) => println!(
                "ok   {}: {} ({} steps, n = {}, m = {})",
                path.display(),
                s.name,
                s.steps,
                s.state_dim,
                s.input_dim
            ),
            Err(e) => {
                bad += 1;
                println!("FAIL {e:?}\n     {e}");
            }
        }
    }
    std::process::exit(if bad == 0 { 0 } else { 2 });
}
