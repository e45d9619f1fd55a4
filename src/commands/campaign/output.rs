//! What a campaign writes into its folder, and reads back to resume:
//!
//! * `runs.jsonl`: one finished run per line (a [`CampaignRun`] with its `run` index),
//!   appended and flushed as each run finishes, in the order they finish. It is lossless
//!   (the CSV joins the failure messages), so `--resume` reads it; a line cut short by a
//!   kill is dropped.
//! * `campaign.csv`: the same rows, appended as they finish too (for `tail -f`), and
//!   rewritten in run order when the campaign ends or is interrupted.
//! * `campaign.json` and `campaign.png`: written when the campaign ends or is interrupted.
//!
//! The final files are written to a temporary name and renamed, so that a kill while
//! writing leaves the previous version, never half a file.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use feasible_vocab::{Campaign, CampaignRun};
use serde::Serialize;

use crate::exit::Failure;

/// Column names of `campaign.csv`, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "run",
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

/// The file names in a campaign folder.
pub const CSV: &str = "campaign.csv";
/// The campaign document.
pub const JSON: &str = "campaign.json";
/// The figure.
pub const PNG: &str = "campaign.png";
/// The journal of finished runs.
pub const JOURNAL: &str = "runs.jsonl";

/// One `campaign.csv` row, the cells of [`CSV_COLUMNS`] in order (the CSV writer
/// quotes a cell only when it holds a comma, a quote or a line break).
///
/// Numbers are printed in their shortest exact form (Rust's `Display`, which the
/// writer's own float format is not: it would print `1.0` and `1e-5` for `1` and
/// `0.00001`), so a row is the same on any machine that computed the same run.
#[derive(Serialize)]
struct CsvRow<'a> {
    run: Option<u64>,
    #[serde(serialize_with = "shortest")]
    value: f64,
    seed: Option<u64>,
    passed: bool,
    #[serde(serialize_with = "shortest_or_empty")]
    entered_w_s: Option<f64>,
    #[serde(serialize_with = "shortest_or_empty")]
    max_state_violation: Option<f64>,
    #[serde(serialize_with = "shortest_or_empty")]
    max_input_violation: Option<f64>,
    local: u64,
    warm_start: u64,
    recomputed: u64,
    restarted: u64,
    failed: u64,
    failure_count: Option<u64>,
    #[serde(serialize_with = "shortest_or_empty")]
    final_state_norm: Option<f64>,
    failed_expectations: String,
    error: &'a str,
}

impl<'a> CsvRow<'a> {
    fn of(r: &'a CampaignRun) -> Self {
        CsvRow {
            run: r.run,
            value: r.value,
            seed: r.seed,
            passed: r.passed,
            entered_w_s: r.entered_w_s,
            max_state_violation: r.max_state_violation,
            max_input_violation: r.max_input_violation,
            local: r.counts.local,
            warm_start: r.counts.warm_start,
            recomputed: r.counts.recomputed,
            restarted: r.counts.restarted,
            failed: r.counts.failed,
            failure_count: r.failure_count,
            final_state_norm: r.final_state_norm,
            failed_expectations: r.failures.join("; "),
            error: r.error.as_deref().unwrap_or(""),
        }
    }
}

fn shortest<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

/// A missing number is an empty cell.
fn shortest_or_empty<S: serde::Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => s.collect_str(v),
        None => s.serialize_none(),
    }
}

/// Header and rows are written explicitly (no header inferred from the first row), so
/// that a campaign without rows still gets its header.
fn csv_writer<W: Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().has_headers(false).from_writer(w)
}

fn csv_text(header: bool, rows: &[CampaignRun]) -> anyhow::Result<String> {
    let mut w = csv_writer(Vec::new());
    if header {
        w.write_record(CSV_COLUMNS)?;
    }
    for r in rows {
        w.serialize(CsvRow::of(r))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| anyhow!("cannot write the CSV: {}", e.error()))?;
    Ok(String::from_utf8(bytes)?)
}

/// The CSV header line (with its newline); the journal writes its header with the rows
/// ([`Journal::create`]), so only the tests ask for it alone.
#[cfg(test)]
fn csv_header() -> anyhow::Result<String> {
    csv_text(true, &[])
}

/// One run as a CSV line (with its newline): empty cells for missing numbers.
pub fn csv_row(r: &CampaignRun) -> anyhow::Result<String> {
    csv_text(false, std::slice::from_ref(r))
}

/// The campaign as CSV: a header of [`CSV_COLUMNS`], one row per run in the order given.
pub fn csv(c: &Campaign) -> anyhow::Result<String> {
    csv_text(true, &c.runs)
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = tmp_name(path);
    std::fs::write(&tmp, bytes).with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
}

fn tmp_name(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

/// Writes `campaign.csv`, `campaign.json` and `campaign.png` of `c` (rows already in run
/// order) into `dir`; returns their paths.
pub fn write_results(dir: &Path, c: &Campaign, size: (u32, u32)) -> Result<[PathBuf; 3], Failure> {
    let csv_path = dir.join(CSV);
    let text = csv(c).map_err(Failure::aborted)?;
    write_atomic(&csv_path, text.as_bytes()).map_err(Failure::aborted)?;
    let json_path = dir.join(JSON);
    let text = serde_json::to_string_pretty(c).map_err(Failure::aborted)? + "\n";
    write_atomic(&json_path, text.as_bytes()).map_err(Failure::aborted)?;
    let png_path = dir.join(PNG);
    if c.runs.is_empty() {
        // Nothing finished: no curve to draw, and no stale figure left behind.
        let _ = std::fs::remove_file(&png_path);
    } else {
        let tmp = dir.join(format!("campaign.tmp-{}.png", std::process::id()));
        feasible_plot::plot_campaign(c, &tmp, size).map_err(Failure::aborted)?;
        std::fs::rename(&tmp, &png_path)
            .with_context(|| format!("{}: cannot write", png_path.display()))
            .map_err(Failure::aborted)?;
    }
    Ok([csv_path, json_path, png_path])
}

/// The append-only record of finished runs: `runs.jsonl` and `campaign.csv`.
pub struct Journal {
    jsonl: File,
    csv: File,
    jsonl_path: PathBuf,
    csv_path: PathBuf,
}

impl Journal {
    /// Starts the journal in `dir` with the runs `kept` (from an earlier attempt, in run
    /// order), replacing whatever the files held.
    pub fn create(dir: &Path, kept: &[CampaignRun]) -> anyhow::Result<Journal> {
        let jsonl_path = dir.join(JOURNAL);
        let csv_path = dir.join(CSV);
        let mut lines = String::new();
        for r in kept {
            lines.push_str(&serde_json::to_string(r)?);
            lines.push('\n');
        }
        let csv = csv_text(true, kept)?;
        write_atomic(&jsonl_path, lines.as_bytes())?;
        write_atomic(&csv_path, csv.as_bytes())?;
        let open = |p: &Path| {
            OpenOptions::new()
                .append(true)
                .open(p)
                .with_context(|| format!("{}: cannot open for appending", p.display()))
        };
        Ok(Journal {
            jsonl: open(&jsonl_path)?,
            csv: open(&csv_path)?,
            jsonl_path,
            csv_path,
        })
    }

    /// Appends one finished run to both files, each line in one write, flushed.
    pub fn append(&mut self, r: &CampaignRun) -> anyhow::Result<()> {
        let mut line = serde_json::to_string(r)?;
        line.push('\n');
        self.jsonl
            .write_all(line.as_bytes())
            .and_then(|()| self.jsonl.flush())
            .with_context(|| format!("{}: cannot append", self.jsonl_path.display()))?;
        let row = csv_row(r)?;
        self.csv
            .write_all(row.as_bytes())
            .and_then(|()| self.csv.flush())
            .with_context(|| format!("{}: cannot append", self.csv_path.display()))
    }
}

/// The runs in `dir/runs.jsonl`. A last line without its newline (cut short by a kill)
/// is dropped; any other line that does not parse is an error naming the line.
pub fn read_journal(dir: &Path) -> anyhow::Result<Vec<CampaignRun>> {
    let path = dir.join(JOURNAL);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(anyhow!(e).context(format!("{}: cannot read", path.display()))),
    };
    let complete = match text.rfind('\n') {
        Some(end) => &text[..end],
        None => "",
    };
    let mut out = Vec::new();
    for (i, line) in complete.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: CampaignRun = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not a finished run", path.display(), i + 1))?;
        if r.run.is_none() {
            return Err(anyhow!(
                "{}:{}: the run has no `run` index",
                path.display(),
                i + 1
            ));
        }
        out.push(r);
    }
    Ok(out)
}

/// Prints, per swept value, runs and passes, where it stops holding and how the first
/// failing value fails.
pub fn print_table(c: &Campaign) {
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

/// `--require-pass-rate`: the exit code for the runs `c` holds (0, or 1 when the share
/// that passed is below `required`), with a line on stderr saying why.
pub fn pass_rate_verdict(c: &Campaign, required: Option<f64>) -> u8 {
    let passed = c.runs.iter().filter(|r| r.passed).count();
    let total = c.runs.len();
    let rate = if total == 0 {
        0.0
    } else {
        passed as f64 / total as f64
    };
    match required {
        Some(r) if rate < r => {
            eprintln!(
                "feasible campaign: pass rate {rate:.4} ({passed} of {total} runs) is below \
                 --require-pass-rate {r}"
            );
            crate::exit::EXPECTATIONS_FAILED
        }
        _ => crate::exit::OK,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(run: u64, failures: &[&str]) -> CampaignRun {
        CampaignRun {
            run: Some(run),
            value: 0.1 * run as f64,
            seed: Some(run),
            passed: failures.is_empty(),
            failures: failures.iter().map(|s| (*s).to_owned()).collect(),
            final_state_norm: Some(1.0 / 3.0),
            ..CampaignRun::default()
        }
    }

    #[test]
    fn journal_round_trips_runs_and_drops_a_cut_last_line() {
        let dir = std::env::temp_dir().join(format!("feasible-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        // A failure message with "; " in it: the CSV joins them, the journal keeps them apart.
        let kept = vec![row(0, &[]), row(3, &["a; b", "c \"d\""])];
        let mut j = Journal::create(&dir, &kept).unwrap_or_else(|e| panic!("{e}"));
        j.append(&row(6, &["x"])).unwrap_or_else(|e| panic!("{e}"));
        drop(j);
        let back = read_journal(&dir).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, vec![kept[0].clone(), kept[1].clone(), row(6, &["x"])]);
        let csv_text = std::fs::read_to_string(dir.join(CSV)).unwrap_or_else(|e| panic!("{e}"));
        let lines: Vec<&str> = csv_text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(
            lines[2],
            "3,0.30000000000000004,3,false,,,,0,0,0,0,0,,0.3333333333333333,\"a; b; c \"\"d\"\"\","
        );
        // A kill in the middle of a write leaves a line without its newline: dropped.
        let mut f = OpenOptions::new()
            .append(true)
            .open(dir.join(JOURNAL))
            .unwrap_or_else(|e| panic!("{e}"));
        f.write_all(b"{\"run\":9,\"val")
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(read_journal(&dir).map(|r| r.len()).ok(), Some(3));
        // A damaged line in the middle is an error that names it.
        let first = serde_json::to_string(&row(1, &[])).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(dir.join(JOURNAL), format!("{first}\nnot json\n{first}\n"))
            .unwrap_or_else(|e| panic!("{e}"));
        let e = read_journal(&dir).expect_err("damaged");
        assert!(
            format!("{e:#}").contains("runs.jsonl:2: not a finished run"),
            "{e:#}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_document_marks_only_an_interrupted_campaign_partial() {
        let mut c = Campaign {
            scenario: "s".into(),
            parameter: None,
            unit: None,
            runs: vec![row(4, &[])],
            partial: false,
        };
        let whole = serde_json::to_string(&c).unwrap_or_else(|e| panic!("{e}"));
        // An unsharded run and a merge write the same bytes: no `partial` key at all.
        assert!(
            !whole.contains("partial") && whole.contains("\"run\":4"),
            "{whole}"
        );
        c.partial = true;
        let part = serde_json::to_string(&c).unwrap_or_else(|e| panic!("{e}"));
        assert!(part.ends_with(",\"partial\":true}"), "{part}");
        let back: Campaign = serde_json::from_str(&part).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, c);
        let ok = |r: anyhow::Result<String>| r.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            ok(csv(&c)),
            format!("{}{}", ok(csv_header()), ok(csv_row(&c.runs[0])))
        );
        assert!(ok(csv_row(&c.runs[0])).starts_with("4,0.4,4,true,"));
    }

    #[test]
    fn the_row_fields_are_the_columns_and_numbers_print_shortest() {
        // The header is written from CSV_COLUMNS; the row struct must name the same
        // columns in the same order.
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut r = row(2, &["plain text", "with, comma"]);
        r.value = 1.0;
        r.entered_w_s = Some(0.00001);
        w.serialize(CsvRow::of(&r))
            .unwrap_or_else(|e| panic!("{e}"));
        let bytes = w.into_inner().unwrap_or_else(|e| panic!("{}", e.error()));
        let text = String::from_utf8(bytes).unwrap_or_else(|e| panic!("{e}"));
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], CSV_COLUMNS.join(","));
        assert_eq!(
            lines[1],
            "2,1,2,false,0.00001,,,0,0,0,0,0,,0.3333333333333333,\"plain text; with, comma\","
        );
    }
}
