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

mod common;

use std::path::Path;
use std::time::Duration;

use common::*;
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

#[test]
fn merged_shards_are_byte_identical_to_the_unsharded_campaign() {
    let dir = scratch("campaign-shards");
    let path = write_scenario(&dir, RANDOM);
    let whole = dir.join("whole");
    let mut args = SHARDED_SWEEP.to_vec();
    args.extend_from_slice(&["--jobs", "2"]);
    let o = campaign(&dir, Some(&path), &args, &whole);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    // Rows in run order, each with its index, whatever order the two threads finished in.
    assert_eq!(
        run_column(&whole.join("campaign.csv")),
        (0..SHARDED_RUNS as u64).collect::<Vec<_>>()
    );
    let csv_text = String::from_utf8(bytes(&whole.join("campaign.csv"))).unwrap_or_default();
    assert!(csv_text.starts_with("run,value,seed,passed,"), "{csv_text}");
    let m = read_json(&whole.join("shard.json"));
    assert_eq!(
        (&m["shard_index"], &m["shard_count"], &m["runs_total"]),
        (&Value::from(0), &Value::from(1), &Value::from(SHARDED_RUNS))
    );
    assert_eq!(m["complete"], true);

    for n in [1usize, 3, 7] {
        let shards: Vec<std::path::PathBuf> = (0..n)
            .map(|i| dir.join(format!("n{n}-shard-{i}")))
            .collect();
        for (i, shard_dir) in shards.iter().enumerate() {
            let mut args = SHARDED_SWEEP.to_vec();
            let spec = format!("{i}/{n}");
            args.extend_from_slice(&["--shard", &spec]);
            let o = campaign(&dir, Some(&path), &args, shard_dir);
            assert_eq!(o.code, Some(0), "shard {spec}: {}", o.describe());
            // Shard i of n holds the runs r with r % n == i.
            let want: Vec<u64> = (0..SHARDED_RUNS as u64)
                .filter(|r| *r as usize % n == i)
                .collect();
            assert_eq!(run_column(&shard_dir.join("campaign.csv")), want, "{spec}");
        }
        // Any order of the folders.
        let mut given: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
        given.reverse();
        let merged = dir.join(format!("n{n}-merged"));
        let o = merge(&dir, &given, &[], &merged);
        assert_eq!(o.code, Some(0), "merge of {n}: {}", o.describe());
        assert_same_results(&whole, &merged);
    }
}

#[test]
fn shard_auto_reads_the_job_array_and_the_indexed_job() {
    let dir = scratch("campaign-auto");
    let path = write_scenario(&dir, CONSTANT);
    let sweep = ["--sweep", "plant.disturbance.0.value=0:0.45:4"];
    let whole = dir.join("whole");
    let o = campaign(&dir, Some(&path), &sweep, &whole);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let run_auto = |env: &[(&str, &str)], out: &Path| {
        let mut cmd = std::process::Command::new(FEASIBLE);
        cmd.args(["campaign", &path.to_string_lossy()])
            .args(sweep)
            .args(["--shard", "auto", "-o", &out.to_string_lossy()])
            .current_dir(&dir);
        for var in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_STEP",
            "JOB_COMPLETION_INDEX",
            "FEASIBLE_SHARD_COUNT",
        ] {
            cmd.env_remove(var);
        }
        cmd.envs(env.iter().copied());
        cmd.output().unwrap_or_else(|e| panic!("{FEASIBLE}: {e}"))
    };
    let none = run_auto(&[], &dir.join("none"));
    let err = String::from_utf8_lossy(&none.stderr);
    assert_eq!(none.status.code(), Some(2), "{err}");
    assert!(
        err.contains("SLURM_ARRAY_TASK_ID") && err.contains("JOB_COMPLETION_INDEX"),
        "{err}"
    );
    // Slurm numbers this array 1-2: task 2 is shard 1 of 2.
    let slurm = dir.join("slurm");
    let o = run_auto(
        &[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ],
        &slurm,
    );
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let k8s = dir.join("k8s");
    let o = run_auto(
        &[("JOB_COMPLETION_INDEX", "0"), ("FEASIBLE_SHARD_COUNT", "2")],
        &k8s,
    );
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    for (d, index) in [(&slurm, 1), (&k8s, 0)] {
        let m = read_json(&d.join("shard.json"));
        assert_eq!(
            (m["shard_index"].as_u64(), m["shard_count"].as_u64()),
            (Some(index), Some(2))
        );
        assert_eq!(m["command_line"].as_array().map(Vec::len), Some(9));
    }
    let merged = dir.join("merged");
    let o = merge(&dir, &[&slurm, &k8s], &[], &merged);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    assert_same_results(&whole, &merged);

    // Two of the four runs pass (c <= 1/4): a required rate of 3/4 fails, 1/2 holds, for the
    // merge as for a single run.
    let o = merge(
        &dir,
        &[&slurm, &k8s],
        &["--require-pass-rate", "0.75"],
        &merged,
    );
    assert_eq!(o.code, Some(1), "{}", o.describe());
    assert!(
        o.stderr.contains("pass rate 0.5000 (2 of 4 runs)"),
        "{}",
        o.describe()
    );
    assert!(
        merged.join("campaign.csv").is_file(),
        "written even when below the rate"
    );
    let o = merge(
        &dir,
        &[&slurm, &k8s],
        &["--require-pass-rate", "0.5"],
        &merged,
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let mut args = sweep.to_vec();
    args.extend_from_slice(&["--require-pass-rate", "0.51"]);
    let o = campaign(&dir, Some(&path), &args, &dir.join("rate"));
    assert_eq!(o.code, Some(1), "{}", o.describe());
}

#[test]
fn merge_refuses_a_missing_a_duplicated_and_a_foreign_shard() {
    let dir = scratch("campaign-merge-bad");
    let path = write_scenario(&dir, RANDOM);
    let shard = |spec: &str, extra: &[&str], name: &str| {
        let out = dir.join(name);
        let mut args = SHARDED_SWEEP.to_vec();
        args.extend_from_slice(&["--shard", spec]);
        args.extend_from_slice(extra);
        let o = campaign(&dir, Some(&path), &args, &out);
        assert_eq!(o.code, Some(0), "{spec}: {}", o.describe());
        out
    };
    let s0 = shard("0/3", &[], "s0");
    let s1 = shard("1/3", &[], "s1");
    let s2 = shard("2/3", &[], "s2");
    // The same shard of a campaign with one more --set: another fingerprint.
    let foreign = shard("2/3", &["--set", "controller.mu=0.2"], "foreign");
    let copy = dir.join("s1-copy");
    std::fs::create_dir_all(&copy).unwrap_or_else(|e| panic!("{e}"));
    for f in ["shard.json", "campaign.json", "campaign.csv", "runs.jsonl"] {
        std::fs::copy(s1.join(f), copy.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let out = dir.join("merged");
    let cases: [(Vec<&Path>, Vec<String>); 4] = [
        (
            vec![s0.as_path(), s1.as_path()],
            vec![
                "shard(s) 2 of 3 missing".into(),
                "runs 2, 5, 8 (3 of 9)".into(),
            ],
        ),
        (
            vec![s0.as_path(), s1.as_path(), copy.as_path(), s2.as_path()],
            vec![
                format!("{}: duplicates shard 1/3", copy.display()),
                s1.display().to_string(),
            ],
        ),
        (
            vec![s0.as_path(), s1.as_path(), foreign.as_path()],
            vec![format!(
                "{}: a shard of another campaign",
                foreign.display()
            )],
        ),
        (
            vec![s0.as_path(), s1.as_path(), dir.as_path()],
            vec![format!("{}: no shard.json", dir.display())],
        ),
    ];
    for (given, words) in &cases {
        let o = merge(&dir, given, &[], &out);
        assert_eq!(o.code, Some(2), "{given:?}\n{}", o.describe());
        let lines = o.stderr_lines();
        assert_eq!(lines.len(), 1, "{lines:?}");
        for w in words {
            assert!(lines[0].contains(w.as_str()), "'{w}' not in: {}", lines[0]);
        }
        assert!(!out.join("campaign.csv").exists(), "{given:?} wrote output");
    }
    let o = merge(&dir, &[&s2, &s0, &s1], &[], &out);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    assert_eq!(
        run_column(&out.join("campaign.csv")),
        (0..SHARDED_RUNS as u64).collect::<Vec<_>>()
    );
}

#[test]
fn resume_skips_the_finished_runs_and_refuses_another_campaign() {
    let dir = scratch("campaign-resume");
    let path = write_scenario(&dir, RANDOM);
    let whole = dir.join("whole");
    let o = campaign(&dir, Some(&path), &SHARDED_SWEEP, &whole);
    assert_eq!(o.code, Some(0), "{}", o.describe());

    // An attempt that was killed after four runs (the last line half written), with one
    // finished row marked so that a recomputed row would show.
    let part = dir.join("part");
    std::fs::create_dir_all(&part).unwrap_or_else(|e| panic!("{e}"));
    std::fs::copy(whole.join("shard.json"), part.join("shard.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    let journal = String::from_utf8(bytes(&whole.join("runs.jsonl"))).unwrap_or_default();
    let lines: Vec<&str> = journal.lines().collect();
    assert_eq!(lines.len(), SHARDED_RUNS);
    let mut kept: Vec<Value> = lines[..4]
        .iter()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    kept[1]["final_state_norm"] = Value::from(123.0);
    let marked_run = kept[1]["run"].as_u64().unwrap_or_else(|| panic!("run"));
    let mut text: String = kept.iter().map(|v| format!("{v}\n")).collect();
    text.push_str(&lines[4][..lines[4].len() / 2]);
    std::fs::write(part.join("runs.jsonl"), text).unwrap_or_else(|e| panic!("{e}"));

    let o = campaign(
        &dir,
        Some(&path),
        &[&SHARDED_SWEEP[..], &["--resume"][..]].concat(),
        &part,
    );
    assert_eq!(o.code, Some(0), "{}", o.describe());
    assert!(
        o.stderr
            .contains("4 of 9 runs of shard 0/1 already finished"),
        "{}",
        o.describe()
    );
    let (header, rows) = read_csv(&part.join("campaign.csv"));
    assert_eq!(rows.len(), SHARDED_RUNS);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(cell(&header, row, "run"), i.to_string());
        let norm = cell(&header, row, "final_state_norm");
        assert_eq!(norm == "123", i as u64 == marked_run, "run {i}: {norm}");
    }
    // Restoring the marked value gives the uninterrupted campaign, byte for byte.
    let csv_text = String::from_utf8(bytes(&part.join("campaign.csv"))).unwrap_or_default();
    let want_text = String::from_utf8(bytes(&whole.join("campaign.csv"))).unwrap_or_default();
    let differing: Vec<(&str, &str)> = csv_text
        .lines()
        .zip(want_text.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert_eq!(differing.len(), 1, "{differing:?}");

    // The same folder, another campaign: refused, nothing touched.
    let before = bytes(&part.join("campaign.csv"));
    let o = campaign(&dir, Some(&path), &["--seeds", "2", "--resume"], &part);
    assert_eq!(o.code, Some(2), "{}", o.describe());
    let lines = o.stderr_lines();
    assert!(
        lines.len() == 1
            && lines[0].contains(&format!(
                "{}: --resume: the folder holds another campaign",
                part.display()
            )),
        "{lines:?}"
    );
    assert!(bytes(&part.join("campaign.csv")) == before);
    let o = campaign(
        &dir,
        Some(&path),
        &[&SHARDED_SWEEP[..], &["--resume", "--shard", "1/2"][..]].concat(),
        &part,
    );
    assert_eq!(o.code, Some(2), "{}", o.describe());
    assert!(
        o.stderr
            .contains("holds shard 0/1 of this campaign, not shard 1/2"),
        "{}",
        o.describe()
    );
}

/// Complete data rows in a CSV being appended to (0 before it exists).
fn csv_rows_so_far(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// Starts a campaign of 60 long runs, waits until `rows` have finished, sends `signal`, and
/// returns what the process left.
fn interrupt(
    dir: &Path,
    scenario: &Path,
    out: &Path,
    extra: &[&str],
    rows: usize,
    signal: &str,
) -> Outcome {
    let scenario_s = scenario.to_string_lossy().into_owned();
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec![
        "campaign",
        &scenario_s,
        "--seeds",
        "60",
        "--jobs",
        "2",
        "-o",
        &out_s,
    ];
    args.extend_from_slice(extra);
    let mut run = start(FEASIBLE, &args, dir);
    let csv = out.join("campaign.csv");
    while csv_rows_so_far(&csv) < rows {
        if run.elapsed() > CAP || matches!(run.child.try_wait(), Ok(Some(_))) {
            run.kill_group();
            panic!(
                "{rows} rows never appeared: {}",
                run.wait_capped(CAP).describe()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = std::process::Command::new("kill")
        .args([signal, &run.pid().to_string()])
        .status()
        .unwrap_or_else(|e| panic!("kill: {e}"));
    assert!(status.success());
    run.wait_capped(CAP)
}

#[test]
fn an_interrupted_campaign_keeps_what_finished_and_resumes() {
    let dir = scratch("campaign-signal");
    let long = scenario(RANDOM)
        .replace(
            &format!("duration_s = {STEPS}.0"),
            &format!("duration_s = {LONG_STEPS}.0"),
        )
        .replace(
            &format!("local = {STEPS}"),
            &format!("local = {LONG_STEPS}"),
        );
    let path = dir.join("long.toml");
    std::fs::write(&path, long).unwrap_or_else(|e| panic!("{e}"));
    let out = dir.join("out");

    let o = interrupt(&dir, &path, &out, &[], 2, "-INT");
    assert_eq!(o.code, Some(130), "{}", o.describe());
    assert!(
        o.stderr.contains("interrupted by SIGINT"),
        "{}",
        o.describe()
    );
    let (_, rows) = read_csv(&out.join("campaign.csv"));
    let json = read_json(&out.join("campaign.json"));
    let runs = json["runs"].as_array().map_or(0, Vec::len);
    assert!(rows.len() >= 2 && rows.len() < 60, "{} rows", rows.len());
    assert_eq!(runs, rows.len(), "the JSON holds the rows the CSV holds");
    assert_eq!(json["partial"], true);
    assert!(out.join("campaign.png").is_file());
    let m = read_json(&out.join("shard.json"));
    assert_eq!(
        (&m["complete"], &m["interrupted_by"]),
        (&Value::from(false), &Value::from("SIGINT"))
    );
    assert_eq!(m["runs_finished"].as_u64(), Some(rows.len() as u64));
    // Merging an interrupted shard is refused, naming it.
    let o = merge(&dir, &[&out], &[], &dir.join("merged"));
    assert_eq!(o.code, Some(2), "{}", o.describe());
    assert!(
        o.stderr.contains("is incomplete") && o.stderr.contains("SIGINT"),
        "{}",
        o.describe()
    );

    // Resumed and stopped again with SIGTERM (as scancel and Kubernetes stop a job): the
    // first attempt's rows are kept, the new ones added.
    let first: Vec<Vec<String>> = rows;
    let o = interrupt(&dir, &path, &out, &["--resume"], first.len() + 2, "-TERM");
    assert_eq!(o.code, Some(143), "{}", o.describe());
    let (_, rows) = read_csv(&out.join("campaign.csv"));
    assert!(rows.len() >= first.len() + 2, "{} rows", rows.len());
    for r in &first {
        assert!(rows.contains(r), "row {r:?} of the first attempt lost");
    }
    let m = read_json(&out.join("shard.json"));
    assert_eq!(m["interrupted_by"], "SIGTERM");
}

/// Where `tools/slurm/local-cluster.sh` writes its configuration.
const LOCAL_SLURM_CONF: &str = "/tmp/feasible-slurm/slurm.conf";

/// `SLURM_CONF` for the Slurm commands: the environment's, else the local cluster's.
fn slurm_conf() -> Option<String> {
    std::env::var("SLURM_CONF").ok().or_else(|| {
        Path::new(LOCAL_SLURM_CONF)
            .is_file()
            .then(|| LOCAL_SLURM_CONF.to_owned())
    })
}

/// Whether a Slurm cluster answers, or why not. Without a configuration file the Slurm
/// clients retry for a minute, so that is checked first, and the probe is bounded.
fn slurm_up(conf: Option<&str>) -> Result<(), String> {
    let file = conf.unwrap_or("/etc/slurm/slurm.conf");
    if !Path::new(file).is_file() {
        return Err(format!("no Slurm configuration at {file}"));
    }
    let s = slurm(conf, "timeout", &["20", "sinfo", "-h", "-o", "%T"])?;
    if s.lines()
        .any(|l| ["idle", "mixed", "allocated"].contains(&l.trim()))
    {
        Ok(())
    } else {
        Err(format!("sinfo: no node up: {s:?}"))
    }
}

/// Runs a Slurm client command; its stdout, or why it failed.
fn slurm(conf: Option<&str>, program: &str, args: &[&str]) -> Result<String, String> {
    let mut cmd = std::process::Command::new(program);
    cmd.args(args);
    if let Some(c) = conf {
        cmd.env("SLURM_CONF", c);
    }
    let o = cmd.output().map_err(|e| format!("{program}: {e}"))?;
    if o.status.success() {
        Ok(String::from_utf8_lossy(&o.stdout).into_owned())
    } else {
        Err(format!(
            "{program} {args:?}: {}: {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        ))
    }
}

/// Waits (at most `cap`) until job `id` has left the queue; its final state.
fn wait_for_job(conf: Option<&str>, id: &str, cap: Duration) -> String {
    let start = std::time::Instant::now();
    loop {
        let state = slurm(
            conf,
            "squeue",
            &["-h", "-t", "all", "-j", id, "-o", "%T %r"],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let state = state.lines().next().unwrap_or("").trim().to_owned();
        let done = [
            "COMPLETED",
            "FAILED",
            "CANCELLED",
            "TIMEOUT",
            "NODE_FAIL",
            "OUT_OF_MEMORY",
        ];
        if done.iter().any(|d| state.starts_with(d)) {
            return state;
        }
        if state.contains("DependencyNeverSatisfied") || start.elapsed() > cap {
            let _ = slurm(conf, "scancel", &[id]);
            panic!("job {id}: {state} after {:.0?}", start.elapsed());
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// The 4-task job array of `tools/slurm/submit.sh` on a real Slurm cluster, merged by the
/// job that depends on it, gives the unsharded campaign byte for byte. Runs when Slurm is
/// reachable; with `FEASIBLE_SLURM=1` (as `.ci/run` sets after starting
/// `tools/slurm/local-cluster.sh`) an unusable cluster is a failure, not a skip.
#[test]
fn a_slurm_job_array_merges_to_the_unsharded_campaign() {
    let required = std::env::var("FEASIBLE_SLURM").is_ok_and(|v| v == "1");
    let conf = slurm_conf();
    let conf = conf.as_deref();
    let up = slurm_up(conf);
    if let Err(why) = up {
        assert!(
            !required,
            "FEASIBLE_SLURM=1 but the Slurm cluster is unusable (SLURM_CONF={conf:?}): {why}"
        );
        eprintln!(
            "skipped a_slurm_job_array_merges_to_the_unsharded_campaign: no Slurm cluster \
             ({why}); start one with tools/slurm/local-cluster.sh start"
        );
        return;
    }
    let dir = scratch("campaign-slurm");
    let path = write_scenario(&dir, RANDOM);
    let whole = dir.join("whole");
    let o = campaign(&dir, Some(&path), &SHARDED_SWEEP, &whole);
    assert_eq!(o.code, Some(0), "{}", o.describe());

    let out = dir.join("slurm");
    let submit = repo().join("tools/slurm/submit.sh");
    let mut cmd = std::process::Command::new("bash");
    cmd.arg(&submit)
        .args([
            "-n",
            "4",
            "-o",
            &out.to_string_lossy(),
            "--",
            &path.to_string_lossy(),
        ])
        .args(SHARDED_SWEEP)
        .env("FEASIBLE", FEASIBLE)
        .current_dir(&dir);
    if let Some(c) = conf {
        cmd.env("SLURM_CONF", c);
    }
    let sub = cmd
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", submit.display()));
    let stdout = String::from_utf8_lossy(&sub.stdout);
    assert!(
        sub.status.success(),
        "submit: {stdout} {}",
        String::from_utf8_lossy(&sub.stderr)
    );
    let ids: Vec<&str> = stdout.split_whitespace().collect();
    let [array, merge_job] = ids.as_slice() else {
        panic!("submit.sh printed {stdout:?}, not two job ids")
    };
    let state = wait_for_job(conf, merge_job, Duration::from_secs(300));
    let log = |name: &str| std::fs::read_to_string(out.join("logs").join(name)).unwrap_or_default();
    assert!(
        state.starts_with("COMPLETED"),
        "merge job {merge_job} (after array {array}): {state}\n{}\n{}",
        log("merge.out"),
        (0..4)
            .map(|i| log(&format!("shard-{i}.out")))
            .collect::<String>()
    );
    for i in 0..4u64 {
        let m = read_json(&out.join(format!("shard-{i}/shard.json")));
        assert_eq!(
            (m["shard_index"].as_u64(), m["shard_count"].as_u64()),
            (Some(i), Some(4))
        );
    }
    assert_same_results(&whole, &out.join("merged"));
}
