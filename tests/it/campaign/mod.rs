//! `feasible campaign` through the real binary: a sweep against Example 2's invariance
//! margin, sharding and merging, resuming, interruption, and a job array on a real Slurm
//! cluster.
//!
//! The known outcome comes from the paper's Example 2 (Scokaert, Mayne, Rawlings, Section V):
//! plant `x+ = x^2 + u^3`, terminal set `W = {|x| <= 1/2}`, local law `h_L = 0`, and the
//! paper's remark that `h_L` keeps `W` invariant under additive disturbances up to 1/4.
//! The test scenario (written below) starts at `x0 = 0` in `W` and adds a constant `c` to
//! the state every step, so while in `W` the plant is `x+ = x^2 + c`:
//!
//! * `0 <= c <= 1/4`: with `r = (1 - sqrt(1 - 4c)) / 2 <= 1/2` (the smaller fixed point),
//!   `0 <= x_k <= r` implies `0 <= x_{k+1} = x_k^2 + c <= r^2 + c = r`; by induction the
//!   state never leaves `W`, so every step is in mode `local` and `|x_K| <= r`.
//! * `c > 1/4`: `x_{k+1} - x_k = (x_k - 1/2)^2 + c - 1/4 >= c - 1/4 > 0`, so from `x_0 = 0`
//!   the state exceeds 1/2 within `ceil(1/2 / (c - 1/4))` steps: some step is outside `W`,
//!   i.e. not `local`.
//!
//! The scenario's `[expect]` is `min_counts = { local = STEPS }` ("`h_L` alone held `W`"), so
//! theory says exactly: a run passes iff `c <= 1/4` (for `c > 1/4` when
//! `ceil(1/2 / (c - 1/4)) < STEPS`). That is all the sweep asserts about passing; what the
//! MPC does after the state leaves `W` is not asserted.

mod shards;
mod slurm;

use std::path::Path;
use std::time::Duration;

use crate::common::*;
use serde_json::Value;

/// Cap per command (wall time, dev profile, loaded machine): a run is 30 scalar steps.
const CAP: Duration = Duration::from_secs(120);
/// Control steps of the test scenario (`duration_s / dt`).
const STEPS: u64 = 30;
/// Control steps of the runs that are interrupted: long enough that a signal arrives
/// while most of the 60 runs are still to do.
const LONG_STEPS: u64 = 20_000;

fn scenario(disturbance: &str) -> String {
    format!(
        r#"name = "example2-constant"
description = "Example 2 from x0 = 0 inside W with an additive disturbance on the state."
duration_s = {STEPS}.0

[model]
kind = "paper"
name = "example2"
x0 = 0.0

[controller]
algorithm = "suboptimal-dual"
dt = 1.0
horizon = 2
mu = 0.1
Q = 1.0
R = 1.0
u_max = 2.0
x_max = 2.5

[controller.terminal]
kind = "box"
half_widths = 0.5
local_law = "zero"

[plant]
kind = "example2"

{disturbance}

[expect]
min_counts = {{ local = {STEPS} }}
"#
    )
}

const CONSTANT: &str = r#"[[plant.disturbance]]
kind = "constant"
joint = "0"
value = 0.0
bound = 1.0"#;

const RANDOM: &str = r#"[[plant.disturbance]]
kind = "random"
joint = "0"
amplitude = 0.2
seed = 11
sample_period_s = 1.0
bound = 0.2"#;

fn write_scenario(dir: &Path, disturbance: &str) -> std::path::PathBuf {
    let p = dir.join("example2-constant.toml");
    std::fs::write(&p, scenario(disturbance)).unwrap_or_else(|e| panic!("{e}"));
    p
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// One CSV line into cells (RFC 4180 quoting: `"a, ""b"""` is one cell `a, "b"`).
fn split_csv(line: &str) -> Vec<String> {
    let mut cells = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        let cur = cells.last_mut().unwrap_or_else(|| panic!("cell"));
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(String::new()),
            (c, _) => cur.push(c),
        }
    }
    cells
}

/// The CSV as (header, rows of cells).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = split_csv(lines.next().unwrap_or_default());
    let rows: Vec<Vec<String>> = lines.map(split_csv).collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row {r:?}");
    }
    (header, rows)
}

fn cell<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no CSV column {name}"));
    row.get(i).map_or("", String::as_str)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn disturbance_sweep_across_the_invariance_margin() {
    let dir = scratch("campaign-sweep");
    let path = write_scenario(&dir, CONSTANT);
    let path_s = path.to_string_lossy().into_owned();

    // The margin as `feasible terminal-set` computes it: 1/2 - (1/2)^2 = 1/4 for W = [-1/2, 1/2].
    let ts = run_capped(FEASIBLE, &["terminal-set", &path_s, "--json"], &dir, CAP);
    assert_eq!(ts.code, Some(0), "{}", ts.describe());
    let report: Value =
        serde_json::from_str(&ts.stdout).unwrap_or_else(|e| panic!("{e}: {}", ts.stdout));
    let margin = f(&report["disturbance_margin"][0]);
    assert!((margin - 0.25).abs() < 1e-9, "margin {margin}");

    // c = 0, 0.15, 0.3, 0.45: two inside the margin, two beyond it.
    let out = dir.join("out");
    let o = run_capped(
        FEASIBLE,
        &[
            "campaign",
            &path_s,
            "--sweep",
            "plant.disturbance.0.value=0:0.45:4",
            "--jobs",
            "2",
            "-o",
            &out.to_string_lossy(),
        ],
        &dir,
        CAP,
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    for name in ["campaign.csv", "campaign.json", "campaign.png"] {
        assert!(out.join(name).is_file(), "{name} missing\n{}", o.describe());
    }

    let json = read_json(&out.join("campaign.json"));
    assert_eq!(json["parameter"], "plant.disturbance.0.value");
    assert_eq!(json["scenario"], "example2-constant");
    let runs = json["runs"].as_array().unwrap_or_else(|| panic!("runs"));
    let (header, rows) = read_csv(&out.join("campaign.csv"));
    assert_eq!(runs.len(), 4, "COUNT rows in the JSON");
    assert_eq!(rows.len(), 4, "COUNT rows in the CSV");

    for (i, (r, row)) in runs.iter().zip(&rows).enumerate() {
        let c = f(&r["value"]);
        // The sweep's values, both ends exact.
        let want = [0.0, 0.15, 0.3, 0.45][i];
        assert!((c - want).abs() < 1e-12, "value {c}, want {want}");
        // The CSV row is the JSON run.
        let csv_num = |name: &str| -> f64 {
            cell(&header, row, name)
                .parse()
                .unwrap_or_else(|e| panic!("{name}: {e}"))
        };
        assert_eq!(csv_num("value"), c);
        assert_eq!(cell(&header, row, "passed"), r["passed"].to_string());
        assert_eq!(csv_num("local"), f(&r["counts"]["local"]));
        assert_eq!(csv_num("final_state_norm"), f(&r["final_state_norm"]));
        assert_eq!(csv_num("max_state_violation"), f(&r["max_state_violation"]));
        assert_eq!(csv_num("seed"), 0.0);
        assert_eq!(cell(&header, row, "error"), "");
        let failed: Vec<String> = r["failures"]
            .as_array()
            .unwrap_or_else(|| panic!("failures"))
            .iter()
            .map(|v| v.as_str().unwrap_or_default().to_owned())
            .collect();
        assert_eq!(cell(&header, row, "failed_expectations"), failed.join("; "));
        assert!(r["error"].is_null(), "{r}");
        // Every step is counted in exactly one mode.
        let counted: f64 = ["local", "warm-start", "recomputed", "restarted", "failed"]
            .iter()
            .map(|m| f(&r["counts"][m]))
            .sum();
        assert_eq!(counted, STEPS as f64, "{r}");

        let passed = r["passed"].as_bool().unwrap_or_else(|| panic!("passed"));
        let local = f(&r["counts"]["local"]);
        if c <= margin {
            // Theory (a): W invariant under h_L, every step local, |x_K| <= r(c).
            let root = (1.0 - (1.0 - 4.0 * c).sqrt()) / 2.0;
            assert!(passed, "c = {c} <= 1/4 must pass: {r}");
            assert_eq!(local, STEPS as f64, "{r}");
            assert!(f(&r["final_state_norm"]) <= root + 1e-12, "{r}");
            assert_eq!(f(&r["entered_w_s"]), 0.0, "x0 = 0 is in W: {r}");
        } else {
            // Theory (b): the state leaves W within ceil(1/2 / (c - 1/4)) < STEPS steps.
            assert!((0.5 / (c - 0.25)).ceil() < STEPS as f64);
            assert!(!passed, "c = {c} > 1/4 must fail: {r}");
            assert!(local < STEPS as f64, "{r}");
            let why = r["failures"].to_string();
            assert!(
                why.contains("local"),
                "the failed expectation names the mode: {why}"
            );
        }
    }
    // The summary line says where it stops holding.
    assert!(
        o.stdout
            .contains("holds up to plant.disturbance.0.value = 0.15"),
        "{}",
        o.describe()
    );
    let png = feasible_plot::read_png(&out.join("campaign.png")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((png.width, png.height), feasible_plot::DEFAULT_SIZE);
}

#[test]
fn seeds_only_campaign_varies_the_random_disturbance() {
    let dir = scratch("campaign-seeds");
    let path = write_scenario(&dir, RANDOM);
    let out = dir.join("out");
    let o = run_capped(
        FEASIBLE,
        &[
            "campaign",
            &path.to_string_lossy(),
            "--seeds",
            "3",
            "--jobs",
            "2",
            "-o",
            &out.to_string_lossy(),
        ],
        &dir,
        CAP,
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let json = read_json(&out.join("campaign.json"));
    assert!(json["parameter"].is_null(), "only seeds vary");
    let runs = json["runs"].as_array().unwrap_or_else(|| panic!("runs"));
    assert_eq!(runs.len(), 3);
    let (_, rows) = read_csv(&out.join("campaign.csv"));
    assert_eq!(rows.len(), 3);
    let mut finals = Vec::new();
    for (s, r) in runs.iter().enumerate() {
        assert_eq!(f(&r["seed"]), s as f64, "{r}");
        assert_eq!(f(&r["value"]), s as f64, "the value is the seed: {r}");
        // |p| <= 0.2 <= 1/4: theory (a) with |x| <= r(0.2) for every seed.
        assert_eq!(r["passed"], true, "{r}");
        assert!(
            f(&r["final_state_norm"]) <= (1.0 - 0.2f64.sqrt()) / 2.0 + 1e-12,
            "{r}"
        );
        finals.push(f(&r["final_state_norm"]));
    }
    // Different seeds, different disturbance sequences: the runs differ.
    assert!(
        finals[0] != finals[1] && finals[1] != finals[2],
        "{finals:?}"
    );
}

#[test]
fn bad_sweeps_are_exit_2_with_one_line_naming_the_field() {
    let dir = scratch("campaign-bad");
    let path = write_scenario(&dir, CONSTANT);
    let path_s = path.to_string_lossy().into_owned();
    let out = dir.join("out");
    let out_s = out.to_string_lossy().into_owned();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["--sweep", "plant.disturbance.0.value=0:1"],
            &["START:STOP:COUNT"],
        ),
        (&["--sweep", "plant.disturbance.0.value=0:1:0"], &["COUNT"]),
        (
            &["--sweep", "plant.disturbance.3.value=0:1:2"],
            &["plant.disturbance.3.value", "no index 3"],
        ),
        (
            &["--sweep", "plant.nothing.value=0:1:2"],
            &["plant.nothing", "no `plant.nothing`"],
        ),
        (
            &["--sweep", "model.name=0:1:2"],
            &["model.name", "not a number"],
        ),
        // Past the declared bound of 1: validation rejects the value like a file.
        (
            &["--sweep", "plant.disturbance.0.value=0:2:3"],
            &["plant.disturbance.0.value` = 2", "bound"],
        ),
        (
            &["--sweep", "controller.mu=0:1:3"],
            &["controller.mu", "mu"],
        ),
        // A key the schema does not know, created by the sweep.
        (
            &["--sweep", "plant.disturbance.0.vaule=0:1:2"],
            &["vaule", "unknown field"],
        ),
        (&["--seeds", "3"], &["--seeds", "random"]),
        (&["--jobs", "0"], &["--jobs"]),
        (&["--shard", "3/3"], &["--shard", "not below"]),
        (&["--shard", "0/0"], &["--shard", "at least 1"]),
        (&["--shard", "one/2"], &["--shard", "'one'"]),
        // 4 runs cannot be cut into 5 shards.
        (
            &[
                "--sweep",
                "plant.disturbance.0.value=0:0.45:4",
                "--shard",
                "1/5",
            ],
            &["--shard 1/5", "4 run(s)"],
        ),
        (
            &["--require-pass-rate", "1.5"],
            &["--require-pass-rate", "0 to 1"],
        ),
        // The product is refused before anything is built (it used to abort allocating).
        (
            &[
                "--sweep",
                "plant.disturbance.0.value=0:1:10000",
                "--seeds",
                "10000",
            ],
            &["100000000 runs", "at most 1000000"],
        ),
    ];
    for (args, words) in cases {
        let mut all = vec!["campaign", path_s.as_str(), "-o", out_s.as_str()];
        all.extend_from_slice(args);
        let o = run_capped(FEASIBLE, &all, &dir, CAP);
        assert_eq!(o.code, Some(2), "{args:?}\n{}", o.describe());
        let lines = o.stderr_lines();
        assert_eq!(lines.len(), 1, "one line for {args:?}: {lines:?}");
        for w in *words {
            assert!(lines[0].contains(w), "{args:?}: '{w}' not in: {}", lines[0]);
        }
        assert!(!out.join("campaign.json").exists(), "{args:?} wrote output");
    }
}

/// The Example 2 scenario with a random disturbance whose bound is raised to 0.5, so that
/// amplitudes beyond the margin of 1/4 can be swept.
const SHARDED_SWEEP: [&str; 6] = [
    "--set",
    "plant.disturbance.0.bound=0.5",
    "--sweep",
    "plant.disturbance.0.amplitude=0.1:0.5:3",
    "--seeds",
    "3",
];
/// Runs in [`SHARDED_SWEEP`]: 3 values x 3 seeds.
const SHARDED_RUNS: usize = 9;

/// `feasible campaign SCENARIO ARGS... -o OUT` (or `campaign merge`, when `args` starts so).
fn campaign(dir: &Path, scenario: Option<&Path>, args: &[&str], out: &Path) -> Outcome {
    let scenario_s = scenario.map(|p| p.to_string_lossy().into_owned());
    let out_s = out.to_string_lossy().into_owned();
    let mut all = vec!["campaign"];
    if let Some(s) = &scenario_s {
        all.push(s);
    }
    all.extend_from_slice(args);
    all.extend_from_slice(&["-o", &out_s]);
    run_capped(FEASIBLE, &all, dir, CAP)
}

/// `feasible campaign merge DIRS... [extra] -o OUT`.
fn merge(dir: &Path, shards: &[&Path], extra: &[&str], out: &Path) -> Outcome {
    let dirs: Vec<String> = shards
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let mut args: Vec<&str> = vec!["merge"];
    args.extend(dirs.iter().map(String::as_str));
    args.extend_from_slice(extra);
    campaign(dir, None, &args, out)
}

fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Asserts that two campaign folders hold byte-identical CSV, JSON and figure.
fn assert_same_results(want: &Path, got: &Path) {
    for name in ["campaign.csv", "campaign.json", "campaign.png"] {
        assert!(
            bytes(&want.join(name)) == bytes(&got.join(name)),
            "{name} of {} differs from {}",
            got.display(),
            want.display()
        );
    }
}

fn run_column(path: &Path) -> Vec<u64> {
    let (header, rows) = read_csv(path);
    rows.iter()
        .map(|r| {
            cell(&header, r, "run")
                .parse()
                .unwrap_or_else(|e| panic!("run: {e}"))
        })
        .collect()
}
