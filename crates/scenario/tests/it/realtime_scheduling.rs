//! `[realtime]` OS-scheduling keys (`scheduling`, `plant_core`, `controller_core`,
//! `recorder_core`, `plant_priority`, `controller_priority`, `recorder_nice`): defaults, accepted values,
//! and located errors for bad ones. Whether this machine grants them is decided at run
//! time (`feasible_runner::os_sched`), never here.

use std::path::{Path, PathBuf};

use feasible_scenario::{
    DEFAULT_CONTROLLER_PRIORITY, DEFAULT_PLANT_PRIORITY, DEFAULT_RECORDER_NICE, Scenario,
    ScenarioError, SchedPolicy, SchedulingSpec, load_str,
};

fn base_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/planar2-reach.toml")
}

/// planar2-reach with `section` appended as its `[realtime]` table. Returns the text and
/// the 1-based line number of the section's first key.
fn with_realtime(section: &str) -> (String, usize) {
    let text = std::fs::read_to_string(base_path())
        .unwrap_or_else(|e| panic!("{}: {e}", base_path().display()));
    let text = format!("{}\n[realtime]\n", text.trim_end());
    let first_key_line = text.lines().count() + 1;
    (format!("{text}{section}"), first_key_line)
}

fn ok(section: &str) -> Scenario {
    let (text, _) = with_realtime(section);
    load_str(&text, base_path()).unwrap_or_else(|e| panic!("{e}"))
}

fn errors(section: &str) -> (Vec<ScenarioError>, usize) {
    let (text, line) = with_realtime(section);
    match load_str(&text, base_path()) {
        Ok(_) => panic!("accepted:\n{section}"),
        Err(ScenarioError::Several { errors, .. }) => (errors, line),
        Err(e) => (vec![e], line),
    }
}

/// (field, line, column, message) of a validation error, or a panic naming it.
fn located(e: &ScenarioError) -> (&str, usize, usize, &str) {
    match e {
        ScenarioError::OutOfRange { at, field, message }
        | ScenarioError::Inconsistent { at, field, message } => {
            (field.as_str(), at.line, at.column, message.as_str())
        }
        other => panic!("unexpected error: {other}"),
    }
}

#[test]
fn without_scheduling_keys_nothing_is_changed() {
    let s = ok("max_stale_periods = 2\n");
    assert_eq!(s.realtime.scheduling, SchedulingSpec::default());
    assert_eq!(s.realtime.scheduling.policy, SchedPolicy::Normal);
    assert_eq!(
        (
            s.realtime.scheduling.plant_core,
            s.realtime.scheduling.controller_core,
            s.realtime.scheduling.recorder_nice
        ),
        (None, None, None)
    );
}

#[test]
fn fifo_takes_the_declared_cores_and_priorities_and_nices_the_recorder() {
    let s = ok("scheduling = \"fifo\"\nplant_core = 0\ncontroller_core = 1\n");
    let sc = s.realtime.scheduling;
    assert_eq!(sc.policy, SchedPolicy::Fifo);
    assert_eq!(
        (sc.plant_core, sc.controller_core, sc.recorder_core),
        (Some(0), Some(1), None)
    );
    assert_eq!(
        (sc.plant_priority, sc.controller_priority, sc.recorder_nice),
        (
            DEFAULT_PLANT_PRIORITY,
            DEFAULT_CONTROLLER_PRIORITY,
            Some(DEFAULT_RECORDER_NICE)
        )
    );
    let s = ok(
        "scheduling = \"fifo\"\nplant_priority = 99\ncontroller_priority = 1\n\
                recorder_nice = -5\n",
    );
    let sc = s.realtime.scheduling;
    assert_eq!(
        (sc.plant_priority, sc.controller_priority, sc.recorder_nice),
        (99, 1, Some(-5))
    );
    // Plant and controller may share a core (the plant preempts), the recorder its own.
    let s = ok("scheduling = \"fifo\"\nplant_core = 0\ncontroller_core = 0\nrecorder_core = 1\n");
    let sc = s.realtime.scheduling;
    assert_eq!(
        (sc.plant_core, sc.controller_core, sc.recorder_core),
        (Some(0), Some(0), Some(1))
    );
    // Normal scheduling may still pin and nice.
    let s = ok("scheduling = \"normal\"\nplant_core = 3\nrecorder_nice = 19\n");
    let sc = s.realtime.scheduling;
    assert_eq!(
        (sc.policy, sc.plant_core, sc.recorder_nice),
        (SchedPolicy::Normal, Some(3), Some(19))
    );
}

#[test]
fn out_of_range_values_are_located_and_all_reported() {
    // One error per bad key, each at its value (column after `key = `).
    let (errs, line) = errors(
        "scheduling = \"fifo\"\nplant_core = -1\ncontroller_core = 1024\nplant_priority = 0\n\
         controller_priority = 100\nrecorder_nice = 20\n",
    );
    let got: Vec<(&str, usize, usize)> = errs
        .iter()
        .map(|e| {
            let (f, l, c, _) = located(e);
            (f, l, c)
        })
        .collect();
    assert_eq!(
        got,
        vec![
            ("realtime.plant_core", line + 1, 14),
            ("realtime.controller_core", line + 2, 19),
            ("realtime.plant_priority", line + 3, 18),
            ("realtime.controller_priority", line + 4, 23),
            ("realtime.recorder_nice", line + 5, 17),
        ]
    );
    let (_, _, _, msg) = located(&errs[1]);
    assert!(
        msg.contains("0..=1023") && msg.contains("got 1024"),
        "{msg}"
    );
    let (_, _, _, msg) = located(&errs[2]);
    assert!(msg.contains("1..=99") && msg.contains("got 0"), "{msg}");
    // The message names the file and the place.
    let text = errs[4].to_string();
    assert!(
        text.contains("planar2-reach.toml") && text.contains(&format!(":{}:17", line + 5)),
        "{text}"
    );
}

#[test]
fn priorities_without_fifo_are_conflicts() {
    let (errs, line) = errors("plant_core = 1\nplant_priority = 80\ncontroller_priority = 70\n");
    let got: Vec<(&str, usize)> = errs
        .iter()
        .map(|e| {
            let (f, l, _, _) = located(e);
            (f, l)
        })
        .collect();
    assert_eq!(
        got,
        vec![
            ("realtime.plant_priority", line + 1),
            ("realtime.controller_priority", line + 2),
        ]
    );
    assert!(
        errs.iter()
            .all(|e| matches!(e, ScenarioError::Inconsistent { .. }))
    );
    let (_, _, _, msg) = located(&errs[0]);
    assert!(msg.contains("scheduling = \"fifo\""), "{msg}");
}

#[test]
fn an_unknown_policy_is_an_unknown_variant_at_its_value() {
    let (text, line) = with_realtime("scheduling = \"deadline\"\n");
    match load_str(&text, base_path()) {
        Err(ScenarioError::UnknownVariant { at, field, message }) => {
            assert_eq!((field.as_str(), at.line), ("realtime.scheduling", line));
            assert!(
                message.contains("fifo") && message.contains("normal"),
                "{message}"
            );
        }
        Err(e) => panic!("unexpected error: {e}"),
        Ok(_) => panic!("accepted scheduling = \"deadline\""),
    }
}
