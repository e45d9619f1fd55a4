//! The bad-scenario corpus (`tests/bad/*.toml`): each file gives its specific
//! error, and the message names the file, the `line:column` and the field.
//! Positions were checked by hand against the files: they point at the
//! offending key or value (or the table header for a missing key).

use std::path::{Path, PathBuf};

use feasible_scenario::{ScenarioError, load};

fn bad_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad")
}

/// The variant's name, for table-driven assertions.
fn variant(e: &ScenarioError) -> &'static str {
    match e {
        ScenarioError::Read { .. } => "Read",
        ScenarioError::Syntax { .. } => "Syntax",
        ScenarioError::UnknownField { .. } => "UnknownField",
        ScenarioError::MissingField { .. } => "MissingField",
        ScenarioError::UnknownVariant { .. } => "UnknownVariant",
        ScenarioError::WrongType { .. } => "WrongType",
        ScenarioError::BadValue { .. } => "BadValue",
        ScenarioError::OutOfRange { .. } => "OutOfRange",
        ScenarioError::Dimension { .. } => "Dimension",
        ScenarioError::NotPositiveDefinite { .. } => "NotPositiveDefinite",
        ScenarioError::OutsideConstraints { .. } => "OutsideConstraints",
        ScenarioError::MissingFile { .. } => "MissingFile",
        ScenarioError::Inconsistent { .. } => "Inconsistent",
        ScenarioError::Robot { .. } => "Robot",
        ScenarioError::Perturbation { .. } => "Perturbation",
        ScenarioError::Several { .. } => "Several",
        _ => "other",
    }
}

/// (file stem, variant, field, line, column)
const CASES: &[(&str, &str, &str, usize, usize)] = &[
    ("unknown_field", "UnknownField", "controller.horizn", 15, 1),
    ("wrong_type", "WrongType", "controller.horizon", 15, 11),
    ("missing_field", "MissingField", "controller.dt", 12, 1),
    ("mu_zero", "OutOfRange", "controller.mu", 16, 6),
    ("mu_above_one", "OutOfRange", "controller.mu", 16, 6),
    ("budget_zero", "OutOfRange", "controller.budget_us", 17, 13),
    (
        "solver_on_optimal",
        "Inconsistent",
        "controller.solver",
        16,
        10,
    ),
    ("horizon_zero", "OutOfRange", "controller.horizon", 15, 11),
    ("dimension_mismatch_ab", "Dimension", "model.B", 9, 5),
    (
        "q_not_positive_definite",
        "NotPositiveDefinite",
        "controller.Q",
        17,
        5,
    ),
    (
        "q_not_symmetric",
        "NotPositiveDefinite",
        "controller.Q",
        17,
        5,
    ),
    ("negative_r", "NotPositiveDefinite", "controller.R", 18, 5),
    (
        "x0_outside_constraints",
        "OutsideConstraints",
        "model.x0",
        10,
        6,
    ),
    ("missing_urdf", "MissingFile", "model.urdf", 8, 8),
    (
        "unknown_algorithm",
        "UnknownVariant",
        "controller.algorithm",
        13,
        13,
    ),
    (
        "unknown_compute_delay",
        "UnknownVariant",
        "controller.compute_delay",
        17,
        17,
    ),
    ("negative_dt", "OutOfRange", "controller.dt", 14, 6),
    ("unknown_plant_kind", "UnknownVariant", "plant.kind", 28, 8),
    (
        "unknown_terminal_kind",
        "UnknownVariant",
        "controller.terminal.kind",
        23,
        8,
    ),
    (
        "bad_expect_key",
        "UnknownField",
        "expect.enters_terminal_set_within",
        31,
        1,
    ),
    ("bad_toml_syntax", "Syntax", "mu", 16, 5),
    ("duplicate_key", "Syntax", "mu", 17, 1),
    ("ragged_matrix", "Dimension", "model.A", 8, 5),
    ("nan_in_matrix", "OutOfRange", "model.A", 8, 5),
    (
        "plant_step_not_period",
        "Inconsistent",
        "plant.step_s",
        29,
        10,
    ),
    (
        "plant_kind_for_wrong_model",
        "Inconsistent",
        "plant.kind",
        28,
        8,
    ),
    (
        "terminal_box_outside_x",
        "OutsideConstraints",
        "controller.terminal.half_widths",
        24,
        15,
    ),
    (
        "classical_with_terminal_box",
        "Inconsistent",
        "controller.terminal.kind",
        23,
        8,
    ),
    (
        "starts_outside_but_inside",
        "Inconsistent",
        "model.starts_outside_constraints",
        11,
        30,
    ),
    ("negative_count", "BadValue", "expect.failures", 33, 12),
    (
        "expect_after_end",
        "Inconsistent",
        "expect.enters_terminal_set_within_s",
        31,
        32,
    ),
    (
        "disturbance_bound_exceeded",
        "Perturbation",
        "plant.disturbance[0].bound",
        36,
        1,
    ),
    (
        "disturbance_unknown_state",
        "Inconsistent",
        "plant.disturbance[0].joint",
        32,
        1,
    ),
    (
        "missing_csv",
        "MissingFile",
        "plant.disturbance[0].path",
        33,
        1,
    ),
    ("urdf_wrong_dof", "Dimension", "model.target_q", 9, 12),
    (
        "urdf_initial_outside_limits",
        "OutsideConstraints",
        "model.initial_q",
        10,
        13,
    ),
    (
        "urdf_widened_limit",
        "OutOfRange",
        "controller.tau_max",
        19,
        11,
    ),
    ("urdf_lock_unknown_joint", "Robot", "model.lock", 11, 8),
    (
        "disturbance_unknown_field",
        "UnknownField",
        "plant.disturbance[0].impuls",
        35,
        1,
    ),
    (
        "disturbance_unknown_kind",
        "UnknownVariant",
        "plant.disturbance[0].kind",
        31,
        8,
    ),
    (
        "disturbance_missing_bound",
        "MissingField",
        "plant.disturbance[0].bound",
        30,
        1,
    ),
    ("weight_mixed_shapes", "BadValue", "controller.Q", 17, 5),
    (
        "urdf_terminal_box_outside_limits",
        "OutsideConstraints",
        "controller.terminal.half_widths",
        22,
        15,
    ),
    (
        "count_range_inverted",
        "BadValue",
        "expect.failures",
        33,
        12,
    ),
    (
        "loss_fraction_above_one",
        "OutOfRange",
        "expect.max_certificate_loss_fraction_after_entry",
        33,
        45,
    ),
];

#[test]
fn each_bad_file_gives_its_error_with_file_line_column_and_field() {
    let mut failures = Vec::new();
    for &(stem, want_variant, want_field, line, column) in CASES {
        let file = format!("{stem}.toml");
        let path = bad_dir().join(&file);
        let e = match load(&path) {
            Ok(_) => {
                failures.push(format!("{file}: loaded, expected {want_variant}"));
                continue;
            }
            Err(e) => e,
        };
        let msg = e.to_string();
        let got = variant(&e);
        let at = e.location().map(|l| (l.line, l.column));
        let problems = [
            (got != want_variant).then(|| format!("variant {got}, expected {want_variant}")),
            (e.field() != Some(want_field))
                .then(|| format!("field {:?}, expected {want_field}", e.field())),
            (at != Some((line, column))).then(|| format!("at {at:?}, expected {line}:{column}")),
            (!msg.contains(&file)).then(|| "message lacks the file name".to_owned()),
            (!msg.contains(&format!(":{line}:{column}:")))
                .then(|| "message lacks line:column".to_owned()),
            (!msg.contains(want_field)).then(|| "message lacks the field".to_owned()),
        ];
        for p in problems.into_iter().flatten() {
            failures.push(format!("{file}: {p}\n    {msg}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn several_errors_in_one_file_are_all_reported() {
    let path = bad_dir().join("several_errors.toml");
    let e = match load(&path) {
        Ok(_) => panic!("several_errors.toml loaded"),
        Err(e) => e,
    };
    assert_eq!(variant(&e), "Several");
    let fields: Vec<Option<&str>> = e.errors().iter().map(|e| e.field()).collect();
    assert_eq!(
        fields,
        [
            Some("controller.horizon"),
            Some("controller.mu"),
            Some("controller.R")
        ]
    );
    let msg = e.to_string();
    for needle in [
        "several_errors.toml:15:11",
        "several_errors.toml:16:6",
        "several_errors.toml:18:5",
    ] {
        assert!(msg.contains(needle), "{needle} missing in\n{msg}");
    }
}

#[test]
fn the_corpus_has_at_least_15_files_and_every_file_is_in_the_table() {
    let mut stems: Vec<String> = std::fs::read_dir(bad_dir())
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                .collect()
        })
        .unwrap_or_default();
    stems.sort();
    assert!(stems.len() >= 15, "only {} bad files", stems.len());
    for stem in &stems {
        assert!(
            stem == "several_errors" || CASES.iter().any(|c| c.0 == stem),
            "{stem}.toml has no entry in CASES"
        );
    }
}

#[test]
fn check_reports_every_file() {
    let paths: Vec<PathBuf> = ["mu_zero.toml", "negative_dt.toml"]
        .iter()
        .map(|f| bad_dir().join(f))
        .chain(std::iter::once(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../scenarios/paper/example1-dual-suboptimal.toml"),
        ))
        .collect();
    let results = feasible_scenario::check(&paths);
    assert_eq!(results.len(), 3);
    assert!(results[0].1.is_err() && results[1].1.is_err());
    match &results[2].1 {
        Ok(s) => assert_eq!((s.state_dim, s.input_dim, s.steps), (2, 1, 20)),
        Err(e) => panic!("{e}"),
    }
    // A file that cannot be read is an error naming it, not a panic.
    let missing = feasible_scenario::check(&[bad_dir().join("does-not-exist.toml")]);
    match &missing[0].1 {
        Err(e @ ScenarioError::Read { .. }) => {
            assert!(e.to_string().contains("does-not-exist.toml"))
        }
        other => panic!("expected Read, got {other:?}"),
    }
}

/// (file stem under tests/bad/csv/, field, `csv-file:line[:column]` the message
/// names, the fault it states). Lines and columns counted by hand in the CSV files.
const CSV_CASES: &[(&str, &str, &str, &str)] = &[
    (
        "wrong_column_count",
        "plant.disturbance[0].path",
        "wrong_column_count.csv:3:1:",
        "expected 2 columns `t_s, value`, found 3",
    ),
    (
        "non_numeric",
        "plant.disturbance[0].path",
        "non_numeric.csv:3:6:",
        "`abc` is not a number",
    ),
    (
        "nan_value",
        "plant.disturbance[0].path",
        "nan_value.csv:2:6:",
        "`nan` is not finite",
    ),
    (
        "infinite_time",
        "plant.disturbance[0].path",
        "infinite_time.csv:2:1:",
        "`inf` is not finite",
    ),
    (
        "time_not_increasing",
        "plant.disturbance[0].path",
        "time_not_increasing.csv:4:1:",
        "time 0.5 is not after the previous row's time 1",
    ),
    (
        "duplicate_time",
        "plant.disturbance[0].path",
        "duplicate_time.csv:2:1:",
        "time 0 is not after the previous row's time 0",
    ),
    (
        "empty",
        "plant.disturbance[0].path",
        "empty.csv:1:1:",
        "no data rows",
    ),
    (
        "header_only",
        "plant.disturbance[0].path",
        "header_only.csv:1:1:",
        "no data rows",
    ),
    (
        "missing_value",
        "plant.disturbance[0].path",
        "missing_value.csv:3:5:",
        "`` is not a number",
    ),
    (
        "header_after_data",
        "plant.disturbance[0].path",
        "header_after_data.csv:2:1:",
        "`t_s` is not a number",
    ),
    (
        "exceeds_bound",
        "plant.disturbance[0].bound",
        "exceeds_bound.csv:4:",
        "reaches 3, above the declared bound 1",
    ),
    (
        "not_utf8",
        "plant.disturbance[0].path",
        "not_utf8.csv: cannot read",
        "UTF-8",
    ),
];

#[test]
fn each_bad_csv_disturbance_gives_the_csv_file_line_and_fault() {
    let dir = bad_dir().join("csv");
    let mut failures = Vec::new();
    for &(stem, want_field, want_place, want_fault) in CSV_CASES {
        let file = format!("csv_{stem}.toml");
        let e = match load(dir.join(&file)) {
            Ok(_) => {
                failures.push(format!("{file}: loaded, expected a CSV error"));
                continue;
            }
            Err(e) => e,
        };
        let msg = e.to_string();
        let problems = [
            (variant(&e) != "Perturbation").then(|| format!("variant {}", variant(&e))),
            (e.field() != Some(want_field))
                .then(|| format!("field {:?}, expected {want_field}", e.field())),
            e.location()
                .is_none()
                .then(|| "no scenario location".to_owned()),
            (!msg.contains(&file)).then(|| "message lacks the scenario file".to_owned()),
            (!msg.contains(want_place)).then(|| format!("message lacks `{want_place}`")),
            (!msg.contains(want_fault)).then(|| format!("message lacks `{want_fault}`")),
        ];
        for p in problems.into_iter().flatten() {
            failures.push(format!("{file}: {p}\n    {msg}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn every_bad_csv_scenario_is_in_the_csv_table() {
    let stems: Vec<String> = std::fs::read_dir(bad_dir().join("csv"))
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                .collect()
        })
        .unwrap_or_default();
    assert!(stems.len() >= 10, "only {} bad CSV scenarios", stems.len());
    for stem in &stems {
        assert!(
            CSV_CASES.iter().any(|c| format!("csv_{}", c.0) == *stem),
            "{stem}.toml has no entry in CSV_CASES"
        );
    }
}
