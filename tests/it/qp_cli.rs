//! `feasible qp` end to end: the real binary on JSON instances, a hand-solved problem, the
//! fast solver against clarabel, and bad input (exit 2 naming the field or the file).

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::*;

const CAP: Duration = Duration::from_secs(60);

fn qp(args: &[&str]) -> Outcome {
    let mut all = vec!["qp"];
    all.extend_from_slice(args);
    run_capped(FEASIBLE, &all, &repo(), CAP)
}

fn write(dir: &Path, name: &str, json: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, json).expect("write instance");
    path
}

/// `feasible qp PATH --solver SOLVER --json`, which must succeed.
fn solve(path: &Path, solver: &str) -> serde_json::Value {
    let p = path.to_str().expect("utf-8 path");
    let out = qp(&[p, "--solver", solver, "--json"]);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", out.stdout))
}

fn status(v: &serde_json::Value) -> &str {
    v["status"].as_str().expect("status is a string")
}

/// `x+ = 2x + u`, `N = 1`, `x0 = 1`, cost `x0^2 + u^2 + 3 x1^2`.
const SCALAR: &str = r#"{"A":[[2]],"B":[[1]],"Q":[[1]],"R":[[1]],"P":[[3]],"N":1,"x0":[1]"#;

#[test]
fn scalar_problem_matches_its_closed_form_on_both_solvers() {
    let dir = scratch("qp-scalar");
    // Unconstrained: minimise 1 + u^2 + 3 (2 + u)^2; the derivative 2u + 6(2 + u) vanishes
    // at u = -1.5, so x1 = 0.5 and the objective is 1 + 2.25 + 0.75 = 4.
    let free = write(&dir, "free.json", &format!("{SCALAR}}}"));
    // With the ellipsoid 3 x1^2 <= 0.12, i.e. |x1| <= 0.2: the objective is convex in u
    // and the free optimum x1 = 0.5 is outside, so x1 = 0.2, u = -1.8 and the objective
    // is 1 + 3.24 + 0.12 = 4.36.
    let ellipsoid = write(
        &dir,
        "ellipsoid.json",
        &format!(r#"{SCALAR},"terminal":{{"kind":"ellipsoid","alpha":0.12}}}}"#),
    );
    for solver in ["fast", "clarabel"] {
        for (path, u, x1, objective) in [(&free, -1.5, 0.5, 4.0), (&ellipsoid, -1.8, 0.2, 4.36)] {
            let v = solve(path, solver);
            let what = format!("{solver} on {}", path.display());
            assert_eq!(status(&v), "solved", "{what}: {v}");
            let got_u = rows_f64(&v["u"], "u");
            let got_x = rows_f64(&v["x"], "x");
            assert_eq!((got_u.len(), got_x.len()), (1, 2), "{what}: {v}");
            assert!((got_u[0][0] - u).abs() < 1e-6, "{what}: u {got_u:?}");
            assert!((got_x[0][0] - 1.0).abs() < 1e-12, "{what}: x0 {got_x:?}");
            assert!((got_x[1][0] - x1).abs() < 1e-6, "{what}: x1 {got_x:?}");
            assert!(
                (num(&v["objective"], "objective") - objective).abs() < 1e-6,
                "{what}: {v}"
            );
            // clarabel solves a problem without inequalities in zero iterations.
            assert!(v["iterations"].is_u64(), "{what}: {v}");
        }
    }
}

#[test]
fn table_output_names_every_quantity() {
    let dir = scratch("qp-table");
    let path = write(&dir, "free.json", &format!("{SCALAR}}}"));
    let out = qp(&[path.to_str().expect("utf-8 path")]);
    assert_eq!(out.code, Some(0), "{}", out.describe());
    for key in [
        "status      solved",
        "objective",
        "iterations",
        "solve_us",
        "u (k",
        "x (k",
    ] {
        assert!(out.stdout.contains(key), "missing {key:?}:\n{}", out.stdout);
    }
}

/// SplitMix64, for a reproducible random instance.
struct Rng(u64);

impl Rng {
    fn normal_ish(&mut self) -> f64 {
        // The sum of four uniforms on [-1, 1): zero mean, bell-shaped, enough for data.
        (0..4).map(|_| 2.0 * self.uniform() - 1.0).sum::<f64>() / 2.0
    }

    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rows(r: usize, c: usize, mut f: impl FnMut(usize, usize) -> f64) -> serde_json::Value {
    (0..r)
        .map(|i| (0..c).map(|j| f(i, j)).collect::<Vec<f64>>())
        .collect::<Vec<_>>()
        .into()
}

#[test]
fn fast_solver_agrees_with_clarabel_on_a_random_instance() {
    let (n, m, horizon) = (4, 2, 8);
    let mut rng = Rng(2026);
    let a = rows(n, n, |i, j| {
        f64::from(u8::from(i == j)) * 0.95 + 0.15 * rng.normal_ish()
    });
    let b = rows(n, m, |_, _| rng.normal_ish());
    // Diagonally dominant, so positive definite.
    let q = rows(
        n,
        n,
        |i, j| if i == j { 1.0 + 0.1 * i as f64 } else { 0.05 },
    );
    let r = rows(m, m, |i, j| if i == j { 0.5 } else { 0.1 });
    let p = rows(n, n, |i, j| if i == j { 2.0 } else { 0.1 });
    let x0: Vec<f64> = (0..n).map(|_| rng.normal_ish()).collect();
    let instance = serde_json::json!({
        "A": a, "B": b, "Q": q, "R": r, "P": p, "N": horizon, "x0": x0,
        "u_min": vec![-0.1; m], "u_max": vec![0.1; m],
        "x_min": vec![-3.0; n], "x_max": vec![3.0; n],
        "terminal": {"kind": "ellipsoid", "alpha": 1.0},
    });
    let dir = scratch("qp-random");
    let path = write(&dir, "random.json", &instance.to_string());
    let fast = solve(&path, "fast");
    let oracle = solve(&path, "clarabel");
    assert_eq!(status(&fast), "solved", "{fast}");
    assert_eq!(status(&oracle), "solved", "{oracle}");
    let (fo, co) = (num(&fast["objective"], "f"), num(&oracle["objective"], "c"));
    assert!(
        (fo - co).abs() <= 1e-6 * co.abs().max(1.0),
        "objective {fo} vs {co}"
    );
    let (fu, cu) = (rows_f64(&fast["u"], "u"), rows_f64(&oracle["u"], "u"));
    assert_eq!((fu.len(), cu.len()), (horizon, horizon));
    // Some input bound is active, or the comparison would not exercise the boxes.
    let clipped = cu.iter().flatten().filter(|u| u.abs() > 0.1 - 1e-6).count();
    assert!(clipped > 0, "no active input bound: {cu:?}");
    for (k, (f, c)) in fu.iter().zip(&cu).enumerate() {
        for (a, b) in f.iter().zip(c) {
            assert!((a - b).abs() <= 1e-6, "u_{k}: {f:?} vs {c:?}");
        }
    }
}

#[test]
fn unreachable_terminal_state_is_reported_infeasible_by_both_solvers() {
    // |u| <= 0.5 cannot bring x0 = 1 to x1 = 0 under x+ = 2x + u (it needs u = -2).
    let dir = scratch("qp-infeasible");
    let path = write(
        &dir,
        "infeasible.json",
        &format!(r#"{SCALAR},"u_min":[-0.5],"u_max":[0.5],"terminal":{{"kind":"equality"}}}}"#),
    );
    for solver in ["fast", "clarabel"] {
        let v = solve(&path, solver);
        assert_eq!(status(&v), "infeasible", "{solver}: {v}");
    }
}

#[test]
fn bad_instances_exit_2_naming_the_field_or_the_file() {
    let dir = scratch("qp-bad");
    let ragged = write(
        &dir,
        "ragged.json",
        r#"{"A":[[2]],"B":[[1]],"Q":[[1]],"R":[[1, 0]],"P":[[3]],"N":1,"x0":[1]}"#,
    );
    let crossed = write(
        &dir,
        "crossed.json",
        &format!(r#"{SCALAR},"u_min":[1],"u_max":[0]}}"#),
    );
    let unknown = write(&dir, "unknown.json", &format!(r#"{SCALAR},"horizon":3}}"#));
    let broken = write(&dir, "broken.json", r#"{"A":[[2]"#);
    let missing = dir.join("missing.json");
    let cases: [(&Path, &[&str]); 5] = [
        (&ragged, &["`R`", "ragged.json"]),
        (&crossed, &["`u_min`", "crossed.json"]),
        (&unknown, &["horizon", "unknown.json"]),
        (&broken, &["broken.json"]),
        (&missing, &["missing.json", "cannot read"]),
    ];
    for (path, needles) in cases {
        for solver in ["fast", "clarabel"] {
            let out = qp(&[path.to_str().expect("utf-8 path"), "--solver", solver]);
            assert_eq!(out.code, Some(2), "{}", out.describe());
            let lines = out.stderr_lines();
            assert_eq!(lines.len(), 1, "{}", out.describe());
            for needle in needles {
                assert!(
                    lines[0].contains(needle),
                    "{needle:?} not in {:?}",
                    lines[0]
                );
            }
        }
    }
}
