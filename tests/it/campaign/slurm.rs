//! A campaign as a job array on a real Slurm cluster.

use super::*;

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
