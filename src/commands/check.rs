//! `feasible check FILE...`: validates scenario files and reports every error.

use std::path::PathBuf;

use crate::exit::{BAD_INPUT, Failure, OK};

/// Arguments of `feasible check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scenario files to validate.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print a JSON array (one object per file) instead of lines.
    #[arg(long)]
    pub json: bool,
}

/// Runs `feasible check`: exit 0 when every file is valid, 2 otherwise.
pub fn run(a: &CheckArgs) -> Result<u8, Failure> {
    let results = feasible_scenario::check(&a.files);
    let bad = results.iter().filter(|(_, r)| r.is_err()).count();
    if a.json {
        let rows: Vec<serde_json::Value> = results
            .iter()
            .map(|(path, r)| match r {
                Ok(s) => serde_json::json!({"file": path, "ok": true, "scenario": s}),
                Err(e) => serde_json::json!({"file": path, "ok": false, "error": e.to_string()}),
            })
            .collect();
        let text = serde_json::to_string_pretty(&rows).map_err(Failure::aborted)?;
        println!("{text}");
    } else {
        for (path, r) in &results {
            match r {
                Ok(s) => println!(
                    "ok     {}: {} ({} model, {}, N = {}, {} steps, plant {})",
                    path.display(),
                    s.name,
                    s.model,
                    s.algorithm,
                    s.horizon,
                    s.steps,
                    s.plant
                ),
                Err(e) => eprintln!("error  {e}"),
            }
        }
        println!("{} file(s) checked, {bad} with errors", results.len());
    }
    Ok(if bad == 0 { OK } else { BAD_INPUT })
}
