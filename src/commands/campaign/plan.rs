//! The run list of a campaign: the swept values in order, and at each value the seeds
//! `0 .. N-1`. Run `r` is value `r / N` with seed offset `r % N`; the list is never held in
//! memory, and each run's scenario is built when the run starts.

use std::path::{Path, PathBuf};

use feasible_scenario::Scenario;

use crate::args::Sweep;

use super::field::{offset_seeds, set_field};

/// Most runs one campaign takes: every finished row is kept (about 300 bytes) for the JSON
/// and the figure, by each shard and by the merge, so this bounds their memory near 300 MB.
pub const MAX_RUNS: u64 = 1_000_000;

/// A campaign's run list.
pub struct Plan {
    /// The scenario file (for messages).
    pub path: PathBuf,
    /// The parsed scenario with every `--set` applied.
    pub base: toml::Table,
    /// The swept field.
    pub sweep: Option<Sweep>,
    /// The swept values (one `None` without a sweep).
    pub values: Vec<Option<f64>>,
    /// Seeds per value.
    pub seeds: u64,
}

impl Plan {
    /// The swept value and the seed offset of run `run`.
    pub fn at(&self, run: u64) -> (Option<f64>, u64) {
        let value = usize::try_from(run / self.seeds)
            .ok()
            .and_then(|i| self.values.get(i))
            .copied()
            .flatten();
        (value, run % self.seeds)
    }

    /// The validated scenario of run `run`; the error names the file, the value and the
    /// fault.
    pub fn scenario(&self, run: u64) -> Result<Scenario, String> {
        let (value, seed) = self.at(run);
        let path = self.path.display();
        let mut doc = self.base.clone();
        let mut what = String::new();
        if let (Some(sw), Some(v)) = (&self.sweep, value) {
            set_field(&mut doc, &sw.field, v).map_err(|e| format!("{path}: --sweep {e}"))?;
            what = format!("with `{}` = {v}", sw.field);
        }
        offset_seeds(&mut doc, seed).map_err(|e| format!("{path}: {e}"))?;
        if seed > 0 {
            what = format!("{what} (seed offset {seed})").trim().to_owned();
        }
        let edited = toml::to_string(&doc)
            .map_err(|e| format!("{path}: cannot write the edited scenario: {e}"))?;
        feasible_scenario::load_str(&edited, &self.path).map_err(|e| {
            let msg = strip_location(&e.to_string(), &self.path);
            format!("{path}: {what}: {msg}")
        })
    }

    /// Validates every run before any runs. The seed offsets only change the seeds'
    /// integers, so at each value the first and the last seed stand for all of them.
    pub fn validate(&self) -> Result<(), String> {
        for v in 0..self.values.len() as u64 {
            let first = v * self.seeds;
            self.scenario(first)?;
            if self.seeds > 1 {
                self.scenario(first + self.seeds - 1)?;
            }
        }
        Ok(())
    }
}

/// Drops the `FILE:LINE:COL: ` prefix of a validation error: the line and column refer to
/// the edited text, not to the file.
pub fn strip_location(msg: &str, path: &Path) -> String {
    let prefix = format!("{}:", path.display());
    let Some(rest) = msg.strip_prefix(&prefix) else {
        return msg.to_owned();
    };
    let mut parts = rest.splitn(3, ':');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(l), Some(c), Some(tail))
            if l.bytes().all(|b| b.is_ascii_digit()) && c.bytes().all(|b| b.is_ascii_digit()) =>
        {
            tail.trim_start().to_owned()
        }
        _ => rest.trim_start().to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_index_is_value_major_then_seed() {
        let plan = Plan {
            path: PathBuf::from("s.toml"),
            base: toml::Table::new(),
            sweep: None,
            values: vec![Some(0.5), Some(1.0), Some(2.0)],
            seeds: 4,
        };
        assert_eq!(plan.at(0), (Some(0.5), 0));
        assert_eq!(plan.at(5), (Some(1.0), 1));
        assert_eq!(plan.at(11), (Some(2.0), 3));
    }

    #[test]
    fn strips_only_the_location() {
        let p = Path::new("s.toml");
        assert_eq!(
            strip_location("s.toml:12:3: `controller.mu`: bad", p),
            "`controller.mu`: bad"
        );
        assert_eq!(strip_location("other: x", p), "other: x");
    }
}
