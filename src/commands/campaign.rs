//! `feasible campaign SCENARIO.toml [--sweep FIELD=START:STOP:COUNT] [--seeds N] [--jobs J]
//! -o DIR`: many closed-loop runs of one scenario, in process (lockstep, the same
//! controller and plant code as `sim-loop`: [`feasible_runner::run_in_process`]), sweeping
//! one field of the scenario and/or the seeds of its random disturbances.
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
//!
//! Writes `DIR/campaign.json` (the document of [`feasible_plot::campaign`]),
//! `DIR/campaign.csv` (the same rows) and `DIR/campaign.png` (success rate, time of entry
//! into `W` and largest violation against the swept value). A run that aborts is a row with
//! its error, not a failure of the campaign: the exit code is 0 whenever the campaign ran,
//! 2 on bad input.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, anyhow};
use feasible_plot::{Campaign, CampaignRun, ModeCounts};
use feasible_scenario::Scenario;

use crate::args::{Sweep, field_value, sweep};
use crate::exit::{Failure, OK};

/// Arguments of `feasible campaign`.
#[derive(Debug, clap::Args)]
pub struct CampaignArgs {
    /// The scenario file every run starts from.
    pub scenario: PathBuf,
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
    /// Output folder (created): campaign.csv, campaign.json, campaign.png.
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: PathBuf,
    /// Figure width in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.0)]
    pub width: u32,
    /// Figure height in pixels.
    #[arg(long, default_value_t = feasible_plot::DEFAULT_SIZE.1)]
    pub height: u32,
}

/// One segment of a field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Parses a dotted field path (`plant.disturbance.0.bound`, `model.initial_q[2]`).
pub fn parse_field(field: &str) -> Result<Vec<Segment>, String> {
    let normalised = field.replace('[', ".").replace(']', "");
    let mut out = Vec::new();
    for part in normalised.split('.') {
        let part = part.trim();
        if part.is_empty() {
            return Err(format!("`{field}`: empty segment in the field path"));
        }
        if part.bytes().all(|b| b.is_ascii_digit()) {
            let i = part
                .parse()
                .map_err(|_| format!("`{field}`: index '{part}' is too large"))?;
            out.push(Segment::Index(i));
        } else {
            out.push(Segment::Key(part.to_owned()));
        }
    }
    if !matches!(out.first(), Some(Segment::Key(_))) {
        return Err(format!("`{field}`: must start with a key, e.g. `plant`"));
    }
    Ok(out)
}

/// Writes `value` at `field` in a parsed scenario; the error names the field and the fault.
pub fn set_field(root: &mut toml::Table, field: &str, value: f64) -> Result<(), String> {
    let path = parse_field(field)?;
    let Some((last, parents)) = path.split_last() else {
        return Err(format!("`{field}`: empty field path"));
    };
    let mut here = String::new();
    let mut table: Option<&mut toml::Table> = Some(root);
    let mut array: Option<&mut Vec<toml::Value>> = None;
    for seg in parents {
        let next: &mut toml::Value = match (seg, table.take(), array.take()) {
            (Segment::Key(k), Some(t), _) => t
                .get_mut(k)
                .ok_or_else(|| format!("`{field}`: the scenario has no `{}`", join(&here, k)))?,
            (Segment::Index(i), _, Some(a)) => {
                let len = a.len();
                a.get_mut(*i)
                    .ok_or_else(|| format!("`{field}`: `{here}` has {len} entries, no index {i}"))?
            }
            (Segment::Key(k), None, _) => {
                return Err(format!(
                    "`{field}`: `{here}` is a list; use an index, not `{k}`"
                ));
            }
            (Segment::Index(i), _, None) => {
                return Err(format!("`{field}`: `{here}` is not a list; no index {i}"));
            }
        };
        here = match seg {
            Segment::Key(k) => join(&here, k),
            Segment::Index(i) => format!("{here}.{i}"),
        };
        match next {
            toml::Value::Table(t) => table = Some(t),
            toml::Value::Array(a) => array = Some(a),
            other => {
                return Err(format!(
                    "`{field}`: `{here}` is a {}, not a table or list",
                    other.type_str()
                ));
            }
        }
    }
    let slot: &mut toml::Value = match (last, table, array) {
        (Segment::Key(k), Some(t), _) => t.entry(k.clone()).or_insert(toml::Value::Float(value)),
        (Segment::Index(i), _, Some(a)) => {
            let len = a.len();
            a.get_mut(*i)
                .ok_or_else(|| format!("`{field}`: `{here}` has {len} entries, no index {i}"))?
        }
        (Segment::Key(k), None, _) => {
            return Err(format!(
                "`{field}`: `{here}` is a list; use an index, not `{k}`"
            ));
        }
        (Segment::Index(i), _, None) => {
            return Err(format!("`{field}`: `{here}` is not a list; no index {i}"));
        }
    };
    match slot {
        toml::Value::Float(f) => *f = value,
        toml::Value::Integer(n) => {
            if value.fract() != 0.0 || value.abs() > 9.0e15 {
                return Err(format!(
                    "`{field}`: is a whole number in the scenario, {value} is not"
                ));
            }
            *n = value as i64;
        }
        toml::Value::Array(_) => {
            return Err(format!(
                "`{field}`: is a list; name one entry, e.g. `{field}.0`"
            ));
        }
        other => {
            return Err(format!(
                "`{field}`: is a {}, not a number",
                other.type_str()
            ));
        }
    }
    Ok(())
}

fn join(here: &str, key: &str) -> String {
    if here.is_empty() {
        key.to_owned()
    } else {
        format!("{here}.{key}")
    }
}

/// Adds `offset` to the `seed` of every `random` disturbance; returns how many there are.
pub fn offset_seeds(root: &mut toml::Table, offset: u64) -> Result<usize, String> {
    let Some(list) = root
        .get_mut("plant")
        .and_then(|p| p.get_mut("disturbance"))
        .and_then(toml::Value::as_array_mut)
    else {
        return Ok(0);
    };
    let mut n = 0;
    for (i, d) in list.iter_mut().enumerate() {
        if d.get("kind").and_then(toml::Value::as_str) != Some("random") {
            continue;
        }
        n += 1;
        if let Some(toml::Value::Integer(seed)) = d.get_mut("seed") {
            let off = i64::try_from(offset).map_err(|_| "seed offset too large".to_owned())?;
            *seed = seed
                .checked_add(off)
                .ok_or_else(|| format!("`plant.disturbance.{i}.seed` + {offset} overflows"))?;
        }
    }
    Ok(n)
}

/// One planned run: the swept value (if any), the seed offset and the validated scenario.
struct Planned {
    value: Option<f64>,
    seed: u64,
    scenario: Scenario,
}

/// Runs `feasible campaign`.
pub fn run(a: &CampaignArgs) -> Result<u8, Failure> {
    let path = &a.scenario;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the scenario file", path.display()))
        .map_err(Failure::bad_input)?;
    // The file as written must be valid before anything is edited.
    feasible_scenario::load_str(&text, path).map_err(Failure::bad_input)?;
    let mut base: toml::Table = toml::from_str(&text)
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
    let width_ok = feasible_plot::MIN_SIZE.0..=feasible_plot::MAX_SIDE;
    let height_ok = feasible_plot::MIN_SIZE.1..=feasible_plot::MAX_SIDE;
    if !width_ok.contains(&a.width) || !height_ok.contains(&a.height) {
        return Err(Failure::bad_input(anyhow!(
            "--width/--height: the figure must be {}x{} to {m}x{m} pixels, got {}x{}",
            feasible_plot::MIN_SIZE.0,
            feasible_plot::MIN_SIZE.1,
            a.width,
            a.height,
            m = feasible_plot::MAX_SIDE
        )));
    }

    // Validate every run's scenario before running any.
    let mut planned = Vec::with_capacity(values.len() * a.seeds as usize);
    for value in &values {
        for seed in 0..a.seeds {
            let mut doc = base.clone();
            let mut what = String::new();
            if let (Some(sw), Some(v)) = (&a.sweep, value) {
                set_field(&mut doc, &sw.field, *v)
                    .map_err(|e| Failure::bad_input(anyhow!("{}: --sweep {e}", path.display())))?;
                what = format!("with `{}` = {v}", sw.field);
            }
            offset_seeds(&mut doc, seed).map_err(|e| bad(path, &e))?;
            if seed > 0 {
                what = format!("{what} (seed offset {seed})").trim().to_owned();
            }
            let edited = toml::to_string(&doc)
                .with_context(|| format!("{}: cannot write the edited scenario", path.display()))
                .map_err(Failure::aborted)?;
            let scenario = feasible_scenario::load_str(&edited, path).map_err(|e| {
                let msg = strip_location(&e.to_string(), path);
                Failure::bad_input(anyhow!("{}: {what}: {msg}", path.display()))
            })?;
            planned.push(Planned {
                value: *value,
                seed,
                scenario,
            });
        }
    }

    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("{}: cannot create the output folder", a.output.display()))
        .map_err(Failure::bad_input)?;
    let name = planned
        .first()
        .map_or_else(String::new, |p| p.scenario.name.clone());
    if planned.iter().any(|p| p.scenario.expect.is_empty()) {
        eprintln!(
            "feasible campaign: {}: the scenario has no [expect] block: a run passes when it runs to the end",
            path.display()
        );
    }

    let runs = run_all(&planned, a.jobs as usize);
    let campaign = Campaign {
        scenario: name,
        parameter: a.sweep.as_ref().map(|s| s.field.clone()),
        unit: None,
        runs,
    };
    let json_path = a.output.join("campaign.json");
    let text = serde_json::to_string_pretty(&campaign).map_err(Failure::aborted)?;
    std::fs::write(&json_path, text + "\n")
        .with_context(|| format!("{}: cannot write", json_path.display()))
        .map_err(Failure::bad_input)?;
    let csv_path = a.output.join("campaign.csv");
    std::fs::write(&csv_path, csv(&campaign))
        .with_context(|| format!("{}: cannot write", csv_path.display()))
        .map_err(Failure::bad_input)?;
    let png_path = a.output.join("campaign.png");
    feasible_plot::plot_campaign(&campaign, &png_path, (a.width, a.height))
        .map_err(Failure::aborted)?;
    print_table(&campaign);
    println!(
        "wrote {}, {}, {}",
        csv_path.display(),
        json_path.display(),
        png_path.display()
    );
    Ok(OK)
}

fn bad(path: &Path, msg: &str) -> Failure {
    Failure::bad_input(anyhow!("{}: {msg}", path.display()))
}

/// Drops the `FILE:LINE:COL: ` prefix of a validation error: the line and column refer to
/// the edited text, not to the file.
fn strip_location(msg: &str, path: &Path) -> String {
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

/// Runs every planned scenario on `jobs` threads; rows in plan order.
fn run_all(planned: &[Planned], jobs: usize) -> Vec<CampaignRun> {
    let total = planned.len();
    let next = AtomicUsize::new(0);
    let done = Mutex::new((0usize, 0usize));
    let rows: Mutex<Vec<Option<CampaignRun>>> = Mutex::new(vec![None; total]);
    let tty = std::io::stderr().is_terminal();
    let progress = |passed: bool| {
        let Ok(mut d) = done.lock() else { return };
        d.0 += 1;
        d.1 += usize::from(passed);
        if tty {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\rcampaign: {}/{total} runs, {} passed", d.0, d.1);
            if d.0 == total {
                let _ = writeln!(err);
            }
            let _ = err.flush();
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, total.max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(p) = planned.get(i) else { break };
                    let row = one_run(p);
                    progress(row.passed);
                    if let Ok(mut rows) = rows.lock()
                        && let Some(slot) = rows.get_mut(i)
                    {
                        *slot = Some(row);
                    }
                }
            });
        }
    });
    rows.into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

/// One closed loop, in process; an aborted run is a row with its error.
fn one_run(p: &Planned) -> CampaignRun {
    let value = p.value.unwrap_or(p.seed as f64);
    let opts = feasible_runner::RunOptions::default();
    match feasible_runner::run_in_process(&p.scenario, &opts) {
        Ok(out) => {
            let s = &out.summary;
            let (passed, failures) = match &s.expectations {
                Some(e) => (e.passed, e.failed.clone()),
                None => (true, Vec::new()),
            };
            CampaignRun {
                value,
                seed: Some(p.seed),
                passed,
                entered_w_s: s.entered_terminal_set_at_s,
                max_violation: Some(s.max_state_violation.max(s.max_input_violation)),
                counts: ModeCounts {
                    local: s.counts.local,
                    warm_start: s.counts.warm_start,
                    recomputed: s.counts.recomputed,
                    restarted: s.counts.restarted,
                    failed: s.counts.failed,
                },
                failures,
                max_state_violation: Some(s.max_state_violation),
                max_input_violation: Some(s.max_input_violation),
                failure_count: Some(s.failures()),
                final_state_norm: Some(s.final_state_norm),
                error: None,
            }
        }
        Err(e) => {
            let text = e.to_string();
            CampaignRun {
                value,
                seed: Some(p.seed),
                passed: false,
                failures: vec![format!("the run aborted: {}", one_line(&text))],
                error: Some(one_line(&text)),
                ..CampaignRun::default()
            }
        }
    }
}

fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Column names of `campaign.csv`, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "value",
    "seed",
    "passed",
    "entered_w_s",
    "max_state_violation",
    "max_input_violation",
    "local",
    "warm_start",
    "recomputed",
    "restarted",
    "failed",
    "failure_count",
    "final_state_norm",
    "failed_expectations",
    "error",
];

/// The campaign as CSV: a header of [`CSV_COLUMNS`], one row per run; empty cells for
/// missing numbers; text fields quoted.
pub fn csv(c: &Campaign) -> String {
    let mut out = CSV_COLUMNS.join(",");
    out.push('\n');
    let num = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v}"));
    for r in &c.runs {
        let cells = [
            format!("{}", r.value),
            r.seed.map_or_else(String::new, |s| s.to_string()),
            r.passed.to_string(),
            num(r.entered_w_s),
            num(r.max_state_violation),
            num(r.max_input_violation),
            r.counts.local.to_string(),
            r.counts.warm_start.to_string(),
            r.counts.recomputed.to_string(),
            r.counts.restarted.to_string(),
            r.counts.failed.to_string(),
            r.failure_count.map_or_else(String::new, |n| n.to_string()),
            num(r.final_state_norm),
            quote(&r.failures.join("; ")),
            quote(r.error.as_deref().unwrap_or("")),
        ];
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn quote(s: &str) -> String {
    if s.is_empty() {
        String::new()
    } else {
        format!("\"{}\"", s.replace('"', "\"\""))
    }
}

/// Prints, per swept value, runs and passes, where it stops holding and how the first
/// failing value fails.
fn print_table(c: &Campaign) {
    let curve = feasible_plot::campaign_curve(c);
    let head = c.parameter.as_deref().unwrap_or("seed");
    println!("{head:>24}  runs  passed  with failed step  entered W (s, mean)  max violation");
    for p in &curve {
        let at: Vec<&CampaignRun> = c.runs.iter().filter(|r| r.value == p.value).collect();
        let entered: Vec<f64> = at.iter().filter_map(|r| r.entered_w_s).collect();
        let mean = if entered.is_empty() {
            "never".to_owned()
        } else {
            format!("{:.3}", entered.iter().sum::<f64>() / entered.len() as f64)
        };
        let viol = at
            .iter()
            .filter_map(|r| r.max_violation)
            .fold(0.0_f64, f64::max);
        println!(
            "{:>24}  {:>4}  {:>6}  {:>16}  {:>19}  {viol:.3e}",
            format!("{}", p.value),
            p.runs,
            p.passed,
            p.with_failed_steps,
            mean
        );
    }
    match feasible_plot::holds_up_to(&curve) {
        Some(v) if curve.last().is_some_and(|l| l.value == v) => {
            println!("every run passed, up to {head} = {v}");
        }
        held => {
            let first_fail = curve.iter().find(|p| p.passed < p.runs);
            if let Some(p) = first_fail {
                let why = c
                    .runs
                    .iter()
                    .find(|r| r.value == p.value && !r.passed)
                    .map(|r| r.failures.join("; "))
                    .unwrap_or_default();
                match held {
                    Some(v) => println!("holds up to {head} = {v}; at {} it fails: {why}", p.value),
                    None => println!("fails from the first value {}: {why}", p.value),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> toml::Table {
        toml::from_str(
            r#"
            [model]
            initial_q = [0.1, 0.2]
            name = "x"
            [controller]
            horizon = 2
            [[plant.disturbance]]
            kind = "random"
            seed = 4
            bound = 1.0
            [[plant.disturbance]]
            kind = "pulse"
            bound = 2.0
            "#,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn sets_nested_fields_and_names_faults() {
        let mut d = doc();
        set_field(&mut d, "plant.disturbance.1.bound", 3.5).unwrap_or_else(|e| panic!("{e}"));
        set_field(&mut d, "model.initial_q[1]", -0.5).unwrap_or_else(|e| panic!("{e}"));
        set_field(&mut d, "controller.horizon", 7.0).unwrap_or_else(|e| panic!("{e}"));
        set_field(&mut d, "plant.mass_scale", 1.2).unwrap_or_else(|e| panic!("{e}"));
        let text = toml::to_string(&d).unwrap_or_else(|e| panic!("{e}"));
        let back: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            back["plant"]["disturbance"][1]["bound"].as_float(),
            Some(3.5)
        );
        assert_eq!(back["model"]["initial_q"][1].as_float(), Some(-0.5));
        assert_eq!(back["controller"]["horizon"].as_integer(), Some(7));
        assert_eq!(back["plant"]["mass_scale"].as_float(), Some(1.2));

        let err = |f: &str, v: f64| set_field(&mut doc(), f, v).expect_err(f);
        assert!(err("plant.disturbance.5.bound", 1.0).contains("has 2 entries, no index 5"));
        assert!(err("nothing.x", 1.0).contains("the scenario has no `nothing`"));
        assert!(err("model.initial_q", 1.0).contains("is a list; name one entry"));
        assert!(err("model.name", 1.0).contains("is a string, not a number"));
        assert!(err("controller.horizon", 2.5).contains("whole number"));
        assert!(err("plant.disturbance.x", 1.0).contains("is a list; use an index"));
        assert!(err("0.a", 1.0).contains("must start with a key"));
        assert!(err("model..a", 1.0).contains("empty segment"));
    }

    #[test]
    fn seeds_offset_only_random_disturbances() {
        let mut d = doc();
        assert_eq!(offset_seeds(&mut d, 3), Ok(1));
        assert_eq!(d["plant"]["disturbance"][0]["seed"].as_integer(), Some(7));
        assert!(d["plant"]["disturbance"][1].get("seed").is_none());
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
