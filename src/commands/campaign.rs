//! `feasible campaign SCENARIO.toml [--sweep FIELD=START:STOP:COUNT] [--seeds N] [--jobs J]
//! [--shard I/N|auto] [--resume] [--require-pass-rate R] -o DIR`: many closed-loop runs of
//! one scenario, in process (lockstep, the same controller and plant code as `sim-loop`:
//! [`feasible_runner::run_in_process`]), sweeping one field of the scenario and/or the
//! seeds of its random disturbances; and `feasible campaign merge DIR... -o OUT`, which
//! joins the shards of one campaign run on a cluster.
//!
//! * `FIELD` is a dotted path into the scenario TOML; a segment that is a whole number
//!   indexes an array (`plant.disturbance.0.bound`, `model.initial_q.2`; `name[2]` is
//!   accepted too). The field must hold a number (or be absent from an existing table, so
//!   that a default such as `plant.mass_scale` can be swept); an integer field takes only
//!   whole values. Every swept value is written into the parsed TOML, which is then
//!   validated like a file: a bad `FIELD` or a value the scenario rejects is exit 2, named.
//! * `--seeds N`: run `s = 0 .. N-1` at each value; run `s` adds `s` to the `seed` of every
//!   `random` disturbance (`s = 0` is the file as written). Without `--sweep` only the
//!   seeds vary.
//! * `--set FIELD=VALUE` (repeatable) fixes a field for every run first (e.g. raise a
//!   disturbance's declared `bound` before sweeping its `impulse`).
//! * The command line fixes the run list: run `r` is value `r / N`, seed `r % N`.
//!   `--shard I/N` runs the runs with `r % N == I` (round-robin, so that shards of a sweep
//!   whose runs get slower along the value finish together); `--shard auto` takes `I` and
//!   `N` from a Slurm job array or a Kubernetes Indexed Job. `--resume` skips the runs a
//!   previous attempt in `DIR` finished.
//!
//! Writes `DIR/campaign.json` (the document of [`feasible_vocab::campaign`]),
//! `DIR/campaign.csv` (the same rows, each with its run index) and `DIR/campaign.png`
//! (success rate, time of entry into `W` and largest violation against the swept value),
//! plus `DIR/shard.json` (which campaign and which runs, see [`manifest`]) and
//! `DIR/runs.jsonl` (the finished runs as they finish, see [`output`]).
//!
//! A run that aborts is a row with its error, not a failure of the campaign. Exit codes:
//! 0 when the campaign ran, 1 when `--require-pass-rate` is not met, 2 on bad input,
//! 130 / 143 after SIGINT / SIGTERM (the finished runs written, marked partial).

mod execute;
mod field;
mod manifest;
mod merge;
mod output;
mod plan;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, anyhow};
use feasible_vocab::{Campaign, CampaignRun};

use crate::args::{Shard, ShardArg, Sweep, field_value, fraction, shard, sweep};
use crate::exit::Failure;

pub use field::{Segment, offset_seeds, parse_field, set_field};
pub use manifest::{MANIFEST, Manifest, fingerprint};
pub use merge::MergeArgs;
pub use output::{CSV_COLUMNS, csv};
pub use plan::MAX_RUNS;

use plan::Plan;

/// Arguments of `feasible campaign`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignArgs {
    /// `merge`: join the shards of one campaign.
    #[command(subcommand)]
    pub command: Option<CampaignCommand>,
    /// The scenario file every run starts from.
    #[arg(required = true)]
    pub scenario: Option<PathBuf>,
    /// Sweep one field: COUNT values from START to STOP (FIELD is a dotted path into the
    /// scenario, e.g. `plant.disturbance.0.bound`, `model.initial_q.2`).
    #[arg(long, value_name = "FIELD=START:STOP:COUNT", value_parser = sweep)]
    pub sweep: Option<Sweep>,
    /// Runs per value: run s adds s to the seed of every random disturbance.
    #[arg(long, default_value_t = 1, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub seeds: u64,
    /// Set a field for every run before sweeping (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = field_value)]
    pub set: Vec<(String, f64)>,
    /// Runs in parallel (threads).
    #[arg(long, default_value_t = 1, value_name = "J",
          value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Output folder (created): campaign.csv, campaign.json, campaign.png, shard.json.
    #[arg(short = 'o', long = "output", value_name = "DIR", required = true)]
    pub output: Option<PathBuf>,
    /// Run share I (from 0) of N: the runs whose index r has r % N == I. `auto`: from
    /// SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX/FEASIBLE_SHARD_COUNT.
    #[arg(long, value_name = "I/N|auto", value_parser = shard)]
    pub shard: Option<ShardArg>,
    /// Skip the runs that an earlier attempt of the same campaign finished in DIR.
    #[arg(long)]
    pub resume: bool,
    /// Exit 1 when the share of runs that passed is below R (0 to 1).
    #[arg(long, value_name = "R", value_parser = fraction)]
    pub require_pass_rate: Option<f64>,
    /// Figure width in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.0)]
    pub width: u32,
    /// Figure height in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.1)]
    pub height: u32,
}

/// Subcommands of `feasible campaign`.
#[derive(Debug, clap::Subcommand)]
pub enum CampaignCommand {
    /// Join the shards of one campaign (`--shard I/N` output folders) into the result an
    /// unsharded run writes.
    Merge(MergeArgs),
}

/// Runs `feasible campaign` (or `feasible campaign merge`).
pub fn run(a: &CampaignArgs) -> Result<u8, Failure> {
    if let Some(CampaignCommand::Merge(m)) = &a.command {
        return merge::run(m);
    }
    let (Some(path), Some(out)) = (&a.scenario, &a.output) else {
        return Err(Failure::bad_input(anyhow!(
            "campaign: a SCENARIO and -o DIR are required"
        )));
    };
    let count = a.sweep.as_ref().map_or(1, |s| s.count as u64);
    let total = count * a.seeds;
    if total > MAX_RUNS {
        return Err(Failure::bad_input(anyhow!(
            "--sweep COUNT {count} x --seeds {} = {total} runs: a campaign takes at most \
             {MAX_RUNS}; split it into several campaigns (e.g. parts of the sweep's range)",
            a.seeds
        )));
    }
    let shard = match a.shard {
        None => Shard::WHOLE,
        Some(ShardArg::Fixed(s)) => s,
        Some(ShardArg::Auto) => Shard::from_env(|k| std::env::var(k).ok())
            .map_err(|e| Failure::bad_input(anyhow!(e)))?,
    };
    if shard.count > total {
        return Err(Failure::bad_input(anyhow!(
            "--shard {shard}: the campaign has {total} run(s), fewer than its {} shards",
            shard.count
        )));
    }
    check_size(a.width, a.height)?;
    let bytes = std::fs::read(path)
        .with_context(|| format!("{}: cannot read the scenario file", path.display()))
        .map_err(Failure::bad_input)?;
    let plan = Arc::new(build_plan(a, path, &bytes)?);
    let first = plan
        .scenario(0)
        .map_err(|e| Failure::bad_input(anyhow!(e)))?;
    if first.expect.is_empty() {
        eprintln!(
            "feasible campaign: {}: the scenario has no [expect] block: a run passes when it runs to the end",
            path.display()
        );
    }
    let fp = fingerprint(&bytes, a.sweep.as_ref(), a.seeds, &a.set);

    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))
        .map_err(Failure::bad_input)?;
    let mut rows = earlier_rows(a.resume, out, &fp, shard, total)?;
    let mut manifest = Manifest {
        campaign: fp,
        version: env!("CARGO_PKG_VERSION").to_owned(),
        command_line: std::env::args().collect(),
        scenario: first.name.clone(),
        parameter: a.sweep.as_ref().map(|s| s.field.clone()),
        runs_total: total,
        shard_index: shard.index,
        shard_count: shard.count,
        selection: format!("run % {} == {}", shard.count, shard.index),
        runs_in_shard: shard.len_of(total),
        runs_finished: rows.len() as u64,
        complete: false,
        interrupted_by: None,
    };
    manifest.write(out).map_err(Failure::bad_input)?;
    let mut journal = output::Journal::create(out, &rows).map_err(Failure::bad_input)?;
    for stale in [output::JSON, output::PNG] {
        let _ = std::fs::remove_file(out.join(stale));
    }
    let done: BTreeSet<u64> = rows.iter().filter_map(|r| r.run).collect();
    let step = usize::try_from(shard.count).unwrap_or(usize::MAX);
    let todo: Vec<u64> = (shard.index..total)
        .step_by(step)
        .filter(|r| !done.contains(r))
        .collect();

    execute::catch_signals();
    let stop = execute::run_shard(
        &plan,
        todo,
        a.jobs as usize,
        &mut journal,
        &mut rows,
        manifest.runs_in_shard,
    )
    .map_err(Failure::aborted)?;

    rows.sort_by_key(|r| r.run);
    let campaign = Campaign {
        scenario: first.name,
        parameter: manifest.parameter.clone(),
        unit: None,
        runs: rows,
        partial: stop.is_some(),
    };
    let written = output::write_results(out, &campaign, (a.width, a.height))?;
    manifest.runs_finished = campaign.runs.len() as u64;
    manifest.complete = manifest.runs_finished == manifest.runs_in_shard;
    manifest.interrupted_by = stop.map(|s| s.name().to_owned());
    manifest.write(out).map_err(Failure::aborted)?;
    output::print_table(&campaign);
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
    if let Some(stop) = stop {
        eprintln!(
            "feasible campaign: interrupted by {} after {} of {} runs; the finished runs are in \
             {} (marked partial; --resume runs the rest)",
            stop.name(),
            manifest.runs_finished,
            manifest.runs_in_shard,
            out.display()
        );
        return Ok(stop.exit_code());
    }
    Ok(output::pass_rate_verdict(&campaign, a.require_pass_rate))
}

/// Checks the arguments against the scenario file and builds the validated run list.
fn build_plan(a: &CampaignArgs, path: &Path, bytes: &[u8]) -> Result<Plan, Failure> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| bad(path, &format!("the scenario file is not UTF-8: {e}")))?;
    // The file as written must be valid before anything is edited.
    feasible_scenario::load_str(text, path).map_err(Failure::bad_input)?;
    let mut base: toml::Table = toml::from_str(text)
        .with_context(|| format!("{}", path.display()))
        .map_err(Failure::bad_input)?;
    for (field, value) in &a.set {
        set_field(&mut base, field, *value)
            .map_err(|e| Failure::bad_input(anyhow!("{}: --set {e}", path.display())))?;
    }
    let randoms = offset_seeds(&mut base.clone(), 0).map_err(|e| bad(path, &e))?;
    if a.seeds > 1 && randoms == 0 {
        return Err(bad(
            path,
            "--seeds: the scenario has no `random` disturbance, so every seed gives the same run",
        ));
    }
    if a.sweep.is_none() && a.seeds == 1 {
        eprintln!("feasible campaign: no --sweep and --seeds 1: one run of the file as written");
    }
    let values: Vec<Option<f64>> = match &a.sweep {
        Some(sw) => sw.values().into_iter().map(Some).collect(),
        None => vec![None],
    };
    let plan = Plan {
        path: path.to_path_buf(),
        base,
        sweep: a.sweep.clone(),
        values,
        seeds: a.seeds,
    };
    plan.validate()
        .map_err(|e| Failure::bad_input(anyhow!(e)))?;
    Ok(plan)
}

/// `--resume`: the runs of this shard that an earlier attempt in `dir` finished (in run
/// order); none without `--resume`. A folder of another campaign or shard is exit 2.
fn earlier_rows(
    resume: bool,
    dir: &Path,
    fp: &str,
    shard: Shard,
    total: u64,
) -> Result<Vec<CampaignRun>, Failure> {
    if !resume {
        return Ok(Vec::new());
    }
    let d = dir.display();
    let Some(m) = Manifest::read(dir).map_err(Failure::bad_input)? else {
        if dir.join(output::JOURNAL).exists() {
            return Err(Failure::bad_input(anyhow!(
                "{d}: --resume: runs.jsonl without shard.json: cannot tell which campaign its \
                 runs belong to"
            )));
        }
        eprintln!("feasible campaign: --resume: {d} holds no earlier attempt; running every run");
        return Ok(Vec::new());
    };
    if m.campaign != fp {
        return Err(Failure::bad_input(anyhow!(
            "{d}: --resume: the folder holds another campaign (fingerprint {}, this one {fp}): \
             the scenario file, --sweep, --seeds, --set or the binary differ",
            m.campaign
        )));
    }
    if m.shard() != shard {
        return Err(Failure::bad_input(anyhow!(
            "{d}: --resume: the folder holds shard {} of this campaign, not shard {shard}",
            m.shard()
        )));
    }
    let mut seen = BTreeSet::new();
    let mut rows: Vec<CampaignRun> = output::read_journal(dir)
        .map_err(Failure::bad_input)?
        .into_iter()
        .filter(|r| {
            r.run
                .is_some_and(|i| i < total && shard.holds(i) && seen.insert(i))
        })
        .collect();
    rows.sort_by_key(|r| r.run);
    eprintln!(
        "feasible campaign: --resume: {} of {} runs of shard {shard} already finished in {d}",
        rows.len(),
        shard.len_of(total)
    );
    Ok(rows)
}

/// Checks the figure size (exit 2 outside the plot crate's limits).
fn check_size(width: u32, height: u32) -> Result<(), Failure> {
    let width_ok = feasible_plot::MIN_SIZE.0..=feasible_plot::MAX_SIDE;
    let height_ok = feasible_plot::MIN_SIZE.1..=feasible_plot::MAX_SIDE;
    if width_ok.contains(&width) && height_ok.contains(&height) {
        return Ok(());
    }
    Err(Failure::bad_input(anyhow!(
        "--width/--height: the figure must be {}x{} to {m}x{m} pixels, got {width}x{height}",
        feasible_plot::MIN_SIZE.0,
        feasible_plot::MIN_SIZE.1,
        m = feasible_plot::MAX_SIDE
    )))
}

fn bad(path: &Path, msg: &str) -> Failure {
    Failure::bad_input(anyhow!("{}: {msg}", path.display()))
}
