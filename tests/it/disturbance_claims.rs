//! The disturbance scenarios' claims, checked for every seed of a campaign, and the
//! terminal-set margins they are sized by.
//!
//! A claim in a scenario's `[expect]` is a property of the controller only if it holds for
//! every seed: each test runs `feasible campaign FILE --seeds N` (the campaign adds the run
//! index to every `random` disturbance's seed) and requires all `N` runs to pass, reading
//! `campaign.json`. The margins come from the theory:
//!
//! * Example 2 (`x+ = x^2 + u^3 + p`, `W = [-1/2, 1/2]`, `h_L = 0`): for `|x| <= 1/2` and
//!   `|p| <= 1/4`, `-1/4 <= x^2 + p <= 1/2`, so `W` is invariant; the margin is
//!   `1/2 - (1/2)^2 = 1/4`.
//! * arm7 (`W = {x'Px <= alpha}`, `h_L = -Kx`): a torque `d` held over a period enters the
//!   model as `Bd`, and `W` is invariant when `||Bd||_P <= gamma = (1 - rho) sqrt(alpha)`
//!   (derivation in `src/commands/terminal_set.rs`, `TorqueMargin`). The state margin that
//!   `feasible-mpc` computes independently, `margin_j = gamma / sqrt(P_jj)`, gives the same
//!   `gamma` back.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::*;
use serde_json::Value;

/// Cap per command (wall time, dev profile, 2 loaded cores).
const CAP: Duration = Duration::from_secs(600);

fn scenario(rel: &str) -> PathBuf {
    repo().join("scenarios").join(rel)
}

/// Runs a campaign of `seeds` seeds with `extra` arguments; returns its runs.
fn campaign(file: &Path, seeds: u32, extra: &[&str], tag: &str) -> Vec<Value> {
    let dir = scratch(tag);
    let out = dir.join("out");
    let seeds_s = seeds.to_string();
    let file_s = file.to_string_lossy().into_owned();
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec![
        "campaign",
        file_s.as_str(),
        "--seeds",
        &seeds_s,
        "--jobs",
        "2",
    ];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["-o", &out_s]);
    let o = run_capped(FEASIBLE, &args, &dir, CAP);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    let json = read_json(&out.join("campaign.json"));
    let runs = json["runs"]
        .as_array()
        .unwrap_or_else(|| panic!("campaign.json: no runs"))
        .clone();
    assert_eq!(runs.len(), seeds as usize, "one run per seed");
    runs
}

/// Every run passed; otherwise the failing seeds with their reasons.
fn assert_all_pass(runs: &[Value], what: &str) {
    let failing: Vec<String> = runs
        .iter()
        .filter(|r| r["passed"] != Value::Bool(true))
        .map(|r| format!("seed {}: {} {}", r["seed"], r["failures"], r["error"]))
        .collect();
    assert!(
        failing.is_empty(),
        "{what}: {} of {} runs failed:\n{}",
        failing.len(),
        runs.len(),
        failing.join("\n")
    );
}

fn terminal_set_json(args: &[&str]) -> Value {
    let mut all = vec!["terminal-set"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", "--certify-boxes", "0"]);
    let o = run_capped(FEASIBLE, &all, &repo(), CAP);
    assert_eq!(o.code, Some(0), "{}", o.describe());
    serde_json::from_str(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", o.stdout))
}

#[test]
fn example2_within_the_margin_never_leaves_w_for_any_seed() {
    let file = scenario("theory/example2-random-within-margin.toml");
    // The scenario's amplitude is the margin `feasible terminal-set` reports: 1/2 - 1/4.
    let ts = terminal_set_json(&[&file.to_string_lossy()]);
    let margin = num(&ts["disturbance_margin"][0], "disturbance_margin[0]");
    assert!((margin - 0.25).abs() < 1e-9, "margin {margin}");
    let runs = campaign(&file, 300, &[], "claims-e2-within");
    // The file claims stays_in_terminal_set_after_entry = true and no certificate loss
    // after entry; W is entered in every run (the claim requires it).
    assert_all_pass(&runs, "example2 within the margin");
}

#[test]
fn example2_above_the_margin_loses_and_regains_the_certificate_for_every_seed() {
    // |p| <= 1 = 4 x the margin, for 20 s of the 30: the file claims that W is left after
    // entry, that the loss is reported (at least one restarted step), that every loss episode
    // is regained within 6 s, that no step is `failed` (a feasible plan is always found, the
    // paper's "give up on cost reduction") and that the state stays in X.
    let runs = campaign(
        &scenario("theory/example2-random-above-margin.toml"),
        200,
        &[],
        "claims-e2-above",
    );
    assert_all_pass(&runs, "example2 above the margin");
    for r in &runs {
        // Detected: every run reports restarted steps besides step 0's initial plan.
        assert!(
            num(&r["counts"]["restarted"], "restarted") >= 2.0,
            "seed {}: {}",
            r["seed"],
            r["counts"]
        );
    }
}

/// The torque margin of one joint alone, from `feasible terminal-set --json`'s
/// `torque_margin` (N m).
fn joint_margin(tm: &Value, name: &str) -> f64 {
    let names: Vec<&str> = tm["joints"]
        .as_array()
        .unwrap_or_else(|| panic!("joints"))
        .iter()
        .map(|v| v.as_str().unwrap_or_default())
        .collect();
    let per_joint = vec_f64(&tm["per_joint"], "per_joint");
    let i = names
        .iter()
        .position(|n| *n == name)
        .unwrap_or_else(|| panic!("no joint {name} in {names:?}"));
    per_joint[i]
}

/// Far above the torque margin (sum_j b_j / margin_j = 28.4): the file claims that every lost
/// certificate is reported and regained within 0.1 s, that no accepted plan misses its
/// decrease (no certificate violation) and that no step is `failed`, for every seed; and the
/// claim is not vacuous: certificates are lost.
#[test]
fn arm7_above_the_torque_margin_reports_and_regains_every_lost_certificate() {
    let file = scenario("theory/arm7-torque-above-margin.toml");
    let ts = terminal_set_json(&[&file.to_string_lossy()]);
    let tm = &ts["torque_margin"];
    let at = |name: &str| joint_margin(tm, name);
    // The scenario's torques, 12 N m on joint2 and 3 N m on joint4, are above the margin.
    let used = 12.0 / at("joint2") + 3.0 / at("joint4");
    assert!(used > 1.0, "sum b_j / margin_j = {used}");

    let runs = campaign(&file, 200, &[], "claims-arm7-above");
    assert_all_pass(&runs, "arm7 above the torque margin");
    // Certificates are lost (restarted steps besides step 0's plan) in some runs.
    let lossy = runs
        .iter()
        .filter(|r| num(&r["counts"]["restarted"], "restarted") >= 2.0)
        .count();
    assert!(
        lossy > 0,
        "no run lost its certificate: the claim would be vacuous"
    );
}

#[test]
fn arm7_torque_margin_is_the_state_margin_through_b_and_holds_w_for_every_seed() {
    let file = scenario("theory/arm7-torque-margin.toml");
    let ts = terminal_set_json(&[&file.to_string_lossy()]);
    let tm = &ts["torque_margin"];
    let rho = num(&tm["rho"], "rho");
    let gamma = num(&tm["gamma"], "gamma");
    let alpha = num(&ts["alpha"], "alpha");
    // gamma = (1 - rho) sqrt(alpha), rho from the eigenvalues of P^{-1/2} F'PF P^{-1/2}.
    assert!((gamma - (1.0 - rho) * alpha.sqrt()).abs() < 1e-12);
    // feasible-mpc's state margin (its own rho) is gamma / sqrt(P_jj) for every component.
    let p = rows_f64(&ts["P"], "P");
    let state = vec_f64(&ts["disturbance_margin"], "disturbance_margin");
    for (j, m) in state.iter().enumerate() {
        let g = m * p[j][j].sqrt();
        assert!(
            (g - gamma).abs() <= 1e-6 * gamma,
            "component {j}: {g} vs {gamma}"
        );
    }
    // The scenario's torques (0.4 N m on joint2, 0.1 N m on joint4) satisfy the joint-box
    // condition sum_j b_j / margin_j <= 1.
    let at = |name: &str| joint_margin(tm, name);
    let used = 0.4 / at("joint2") + 0.1 / at("joint4");
    assert!(used <= 1.0, "sum b_j / margin_j = {used}");
    // The norm bound is the worst direction: no joint's own margin is below it.
    let norm = num(&tm["norm_bound"], "norm_bound");
    let per_joint = vec_f64(&tm["per_joint"], "per_joint");
    assert!(per_joint.iter().all(|&m| m >= norm - 1e-12));

    let runs = campaign(&file, 200, &[], "claims-arm7-margin");
    assert_all_pass(&runs, "arm7 within the torque margin");
}

/// The arm7 noise scenarios run 1.5 s instead of 3 s in the test, so that 200 seeds of each
/// take about a minute on 2 cores; their claims do not depend on the duration past the entry
/// into W (at most 0.66 s over 300 seeds).
#[test]
fn arm7_random_noise_claims_hold_for_200_seeds() {
    let runs = campaign(
        &scenario("arm7/random-noise.toml"),
        200,
        &["--set", "duration_s=1.5"],
        "claims-arm7-noise",
    );
    assert_all_pass(&runs, "arm7/random-noise");
}

#[test]
fn arm7_realtime_lockstep_claims_hold_for_200_seeds() {
    let runs = campaign(
        &scenario("arm7/realtime-1khz.toml"),
        200,
        &["--set", "duration_s=1.5"],
        "claims-arm7-realtime",
    );
    assert_all_pass(&runs, "arm7/realtime-1khz");
}
