//! Sharding, merging, resuming and interrupting a campaign.

use super::*;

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
