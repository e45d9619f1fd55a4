//! `feasible campaign merge DIR... -o OUT`: the shards of one campaign into the result an
//! unsharded run writes.
//!
//! Each `DIR` holds a finished shard (`shard.json`, `campaign.json`). The shards must share
//! one fingerprint and one shard count, and their runs must cover the run list exactly
//! once; anything else is exit 2 naming the folder or the missing shards. The merged rows
//! are in run order, so `campaign.csv`, `campaign.json` and `campaign.png` are
//! byte-identical to the unsharded campaign's.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, anyhow};
use feasible_vocab::{Campaign, CampaignRun};

use crate::exit::Failure;

use super::manifest::Manifest;
use super::output::{self, JSON};

/// Arguments of `feasible campaign merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shards' output folders (any order).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Output folder (created): campaign.csv, campaign.json, campaign.png.
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Exit 1 when the share of runs that passed is below R (0 to 1).
    #[arg(long, value_name = "R", value_parser = crate::args::fraction)]
    pub require_pass_rate: Option<f64>,
    /// Figure width in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.0)]
    pub width: u32,
    /// Figure height in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.1)]
    pub height: u32,
}

struct ShardDir {
    dir: PathBuf,
    manifest: Manifest,
    campaign: Campaign,
}

/// Runs `feasible campaign merge`.
pub fn run(a: &MergeArgs) -> Result<u8, Failure> {
    super::check_size(a.width, a.height)?;
    let shards = a
        .dirs
        .iter()
        .map(|d| read_shard(d.clone()))
        .collect::<Result<Vec<_>, _>>()?;
    let Some(first) = shards.first() else {
        return Err(Failure::bad_input(anyhow!("merge: no shard folder given")));
    };
    let (fp, count, total) = (
        first.manifest.campaign.clone(),
        first.manifest.shard_count,
        first.manifest.runs_total,
    );
    let mut by_index: BTreeMap<u64, &ShardDir> = BTreeMap::new();
    for s in &shards {
        let m = &s.manifest;
        if m.campaign != fp || m.runs_total != total {
            return Err(bad(format!(
                "{}: a shard of another campaign (fingerprint {}, {} runs; {} has {fp}, {total} \
                 runs): the scenario file, --sweep, --seeds, --set or the binary differ",
                s.dir.display(),
                m.campaign,
                m.runs_total,
                first.dir.display()
            )));
        }
        if m.shard_count != count {
            return Err(bad(format!(
                "{}: shard {} of a campaign cut into {} shards, but {} is one of {count}",
                s.dir.display(),
                m.shard(),
                m.shard_count,
                first.dir.display()
            )));
        }
        if let Some(other) = by_index.insert(m.shard_index, s) {
            return Err(bad(format!(
                "{}: duplicates shard {} (also in {})",
                s.dir.display(),
                m.shard(),
                other.dir.display()
            )));
        }
    }
    let missing: Vec<u64> = (0..count).filter(|i| !by_index.contains_key(i)).collect();
    if !missing.is_empty() {
        let runs: Vec<u64> = (0..total)
            .filter(|r| missing.contains(&(r % count)))
            .collect();
        return Err(bad(format!(
            "shard(s) {} of {count} missing: runs {} ({} of {total}) are not covered",
            list(&missing, 20),
            list(&runs, 12),
            runs.len()
        )));
    }
    let mut runs: Vec<CampaignRun> = shards
        .iter()
        .flat_map(|s| s.campaign.runs.iter().cloned())
        .collect();
    runs.sort_by_key(|r| r.run);
    // Each shard was checked to hold exactly its own runs, so this is a bug guard.
    if runs.len() as u64 != total || runs.iter().zip(0..).any(|(r, i)| r.run != Some(i)) {
        return Err(Failure::aborted(anyhow!(
            "merge: the shards' runs do not form runs 0..{total} once each"
        )));
    }
    let merged = Campaign {
        scenario: first.campaign.scenario.clone(),
        parameter: first.campaign.parameter.clone(),
        unit: first.campaign.unit.clone(),
        runs,
        partial: false,
    };
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("{}: cannot create the output folder", a.output.display()))
        .map_err(Failure::bad_input)?;
    let written = output::write_results(&a.output, &merged, (a.width, a.height))?;
    output::print_table(&merged);
    println!(
        "merged {count} shard(s), {total} runs; wrote {}",
        written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(output::pass_rate_verdict(&merged, a.require_pass_rate))
}

fn bad(msg: String) -> Failure {
    Failure::bad_input(anyhow!(msg))
}

/// Reads and checks one shard folder: a finished shard that holds exactly its runs.
fn read_shard(dir: PathBuf) -> Result<ShardDir, Failure> {
    let d = dir.display();
    let manifest = Manifest::read(&dir)
        .map_err(Failure::bad_input)?
        .ok_or_else(|| {
            bad(format!(
                "{d}: no shard.json: not the output folder of a campaign"
            ))
        })?;
    if !manifest.complete {
        return Err(bad(format!(
            "{d}: shard {} is incomplete ({} of {} runs finished{}); run it again with --resume",
            manifest.shard(),
            manifest.runs_finished,
            manifest.runs_in_shard,
            manifest
                .interrupted_by
                .as_deref()
                .map(|s| format!(", interrupted by {s}"))
                .unwrap_or_default()
        )));
    }
    let json = dir.join(JSON);
    let text = std::fs::read_to_string(&json)
        .with_context(|| format!("{}: cannot read", json.display()))
        .map_err(Failure::bad_input)?;
    let campaign: Campaign = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}:{}: {e}", json.display(), e.line())))?;
    let shard = manifest.shard();
    if campaign.partial || campaign.runs.len() as u64 != shard.len_of(manifest.runs_total) {
        return Err(bad(format!(
            "{}: {} runs, but shard {shard} of {} runs holds {}",
            json.display(),
            campaign.runs.len(),
            manifest.runs_total,
            shard.len_of(manifest.runs_total)
        )));
    }
    if let Some(r) = campaign.runs.iter().find(|r| {
        !r.run
            .is_some_and(|i| shard.holds(i) && i < manifest.runs_total)
    }) {
        return Err(bad(format!(
            "{}: run {:?} does not belong to shard {shard}",
            json.display(),
            r.run
        )));
    }
    Ok(ShardDir {
        dir,
        manifest,
        campaign,
    })
}

/// `1, 2, 3, ... (and 40 more)`.
fn list(items: &[u64], most: usize) -> String {
    let shown: Vec<String> = items.iter().take(most).map(u64::to_string).collect();
    let mut s = shown.join(", ");
    if items.len() > most {
        s.push_str(&format!(", ... ({} more)", items.len() - most));
    }
    s
}
