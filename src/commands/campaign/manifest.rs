//! `shard.json`: which campaign a folder's runs belong to, and which of its runs they are.
//!
//! The fingerprint identifies the campaign, not the way it is run: it hashes the scenario
//! file's bytes, the normalised `--sweep`, `--seeds` and `--set` arguments and the binary's
//! version, and leaves out `--shard`, `-o`, `--jobs`, `--resume` and the figure size. Two
//! folders with the same fingerprint hold runs of one run list; merge and `--resume` refuse
//! anything else.

use std::path::Path;

use anyhow::{Context, anyhow};
use serde::{Deserialize, Serialize};

use crate::args::{Shard, Sweep};

use super::field::{Segment, parse_field};
use super::output::write_atomic;

/// The manifest's file name.
pub const MANIFEST: &str = "shard.json";

/// The contents of `shard.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The campaign's fingerprint (see the module docs).
    pub campaign: String,
    /// The version of the `feasible` binary that ran the shard.
    pub version: String,
    /// The command line, as given.
    pub command_line: Vec<String>,
    /// The scenario's name.
    pub scenario: String,
    /// The swept field (none: only the seeds vary).
    pub parameter: Option<String>,
    /// Runs in the whole campaign (sweep values times seeds).
    pub runs_total: u64,
    /// This shard's index (from 0).
    pub shard_index: u64,
    /// Number of shards.
    pub shard_count: u64,
    /// Which runs the shard holds, in words.
    pub selection: String,
    /// Runs this shard holds.
    pub runs_in_shard: u64,
    /// Of those, how many have finished.
    pub runs_finished: u64,
    /// Whether every run of the shard has finished.
    pub complete: bool,
    /// The signal that interrupted the shard, if one did (`SIGINT`, `SIGTERM`).
    pub interrupted_by: Option<String>,
}

impl Manifest {
    /// The shard this manifest describes.
    pub fn shard(&self) -> Shard {
        Shard {
            index: self.shard_index,
            count: self.shard_count,
        }
    }

    /// Reads `dir/shard.json`; `Ok(None)` when there is none.
    pub fn read(dir: &Path) -> anyhow::Result<Option<Manifest>> {
        let path = dir.join(MANIFEST);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(anyhow!(e).context(format!("{}: cannot read", path.display()))),
        };
        let m: Manifest = serde_json::from_str(&text).map_err(|e| {
            anyhow!(
                "{}:{}: not a campaign shard manifest: {e}",
                path.display(),
                e.line()
            )
        })?;
        if Shard::new(m.shard_index, m.shard_count).is_err() {
            return Err(anyhow!(
                "{}: shard_index {} is not below shard_count {}",
                path.display(),
                m.shard_index,
                m.shard_count
            ));
        }
        Ok(Some(m))
    }

    /// Writes `dir/shard.json` (through a temporary file and a rename).
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(self)? + "\n";
        write_atomic(&dir.join(MANIFEST), text.as_bytes())
            .with_context(|| format!("{}: cannot write the shard manifest", dir.display()))
    }
}

/// The campaign's fingerprint: 64-bit FNV-1a (stable across machines and Rust versions,
/// unlike std's hasher) of the scenario bytes and the normalised run-list arguments.
/// It guards against mixing up campaigns by mistake, not against forgery.
pub fn fingerprint(
    scenario_bytes: &[u8],
    sweep: Option<&Sweep>,
    seeds: u64,
    set: &[(String, f64)],
) -> String {
    let mut text = format!("feasible {}\n", env!("CARGO_PKG_VERSION"));
    match sweep {
        // `{:?}` prints the shortest exact form: `0.10` and `.1` are the same campaign.
        Some(sw) => text.push_str(&format!(
            "sweep {}={:?}:{:?}:{}\n",
            normal_field(&sw.field),
            sw.start,
            sw.stop,
            sw.count
        )),
        None => text.push_str("sweep none\n"),
    }
    text.push_str(&format!("seeds {seeds}\n"));
    // In order: a later --set of the same field wins, so the order is part of the campaign.
    for (field, value) in set {
        text.push_str(&format!("set {}={value:?}\n", normal_field(field)));
    }
    text.push_str(&format!("scenario {} bytes\n", scenario_bytes.len()));
    let mut h = Fnv1a::default();
    h.write(text.as_bytes());
    h.write(scenario_bytes);
    format!("fnv1a64:{:016x}", h.0)
}

/// `model.initial_q[2]` and ` model . initial_q.2` are the same field.
fn normal_field(field: &str) -> String {
    match parse_field(field) {
        Ok(segs) => segs
            .iter()
            .map(|s| match s {
                Segment::Key(k) => k.clone(),
                Segment::Index(i) => i.to_string(),
            })
            .collect::<Vec<_>>()
            .join("."),
        Err(_) => field.to_owned(),
    }
}

struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(field: &str, start: f64) -> Sweep {
        Sweep {
            field: field.to_owned(),
            start,
            stop: 1.0,
            count: 3,
        }
    }

    #[test]
    fn fnv1a_matches_the_published_test_vectors() {
        // From the FNV reference (Fowler, Noll, Vo): "" and "a" with the 64-bit offset basis.
        let mut h = Fnv1a::default();
        assert_eq!(h.0, 0xcbf2_9ce4_8422_2325);
        h.write(b"a");
        assert_eq!(h.0, 0xaf63_dc4c_8601_ec8c);
        let mut h = Fnv1a::default();
        h.write(b"foobar");
        assert_eq!(h.0, 0x8594_4171_f739_67e8);
    }

    #[test]
    fn fingerprint_sees_the_run_list_and_nothing_else() {
        let base = fingerprint(b"x = 1", Some(&sweep("a.b[2]", 0.1)), 3, &[]);
        assert!(
            base.starts_with("fnv1a64:") && base.len() == 8 + 16,
            "{base}"
        );
        // The same campaign written differently.
        assert_eq!(
            fingerprint(b"x = 1", Some(&sweep("a.b.2", 0.10)), 3, &[]),
            base
        );
        // A different campaign: the file, the sweep, the seeds, a --set.
        for other in [
            fingerprint(b"x = 2", Some(&sweep("a.b.2", 0.1)), 3, &[]),
            fingerprint(b"x = 1", Some(&sweep("a.b.2", 0.2)), 3, &[]),
            fingerprint(b"x = 1", Some(&sweep("a.b.3", 0.1)), 3, &[]),
            fingerprint(b"x = 1", Some(&sweep("a.b.2", 0.1)), 4, &[]),
            fingerprint(b"x = 1", None, 3, &[]),
            fingerprint(
                b"x = 1",
                Some(&sweep("a.b.2", 0.1)),
                3,
                &[("c".to_owned(), 1.0)],
            ),
        ] {
            assert_ne!(other, base);
        }
        let set = |pairs: &[(&str, f64)]| -> Vec<(String, f64)> {
            pairs.iter().map(|(f, v)| ((*f).to_owned(), *v)).collect()
        };
        assert_ne!(
            fingerprint(b"", None, 1, &set(&[("c", 1.0), ("c", 2.0)])),
            fingerprint(b"", None, 1, &set(&[("c", 2.0), ("c", 1.0)])),
            "the last --set of a field wins, so the order matters"
        );
    }
}
