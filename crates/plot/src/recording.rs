//! Traces from rerun recordings (feature `rrd`): the `.rrd` written by `feasible-record`
//! is decoded with [`feasible_record::read_recording`] and its per-step series are turned
//! into [`TraceRecord`]s, its constant limit lines into bounds.
//!
//! What a recording does not give: the simulated time of a step (the decoder returns the
//! series on the `step` timeline only), so the time axis of a figure from a recording is the
//! step index `k`.

use std::collections::BTreeMap;
use std::path::Path;

use feasible_record::{RecordingSummary, read_recording};
use feasible_vocab::{StepMode, TraceRecord};

/// The series path of `rest` (unescaped names) below the entity `base` (plain ASCII path).
fn entity_of(base: &str, rest: &[&str]) -> String {
    let mut all: Vec<&str> = base.split('/').filter(|s| !s.is_empty()).collect();
    all.extend_from_slice(rest);
    feasible_record::entity(&all)
}

use crate::error::PlotError;
use crate::meta::{Bound, PlotMeta};

/// Reads the recording at `path` and returns its steps and the names and bounds it holds.
///
/// Needs `/mode/code` with `/mode/text` (the mode of every step) and the state: `/state/x`
/// (a model) or `/state/q_err` and `/state/qd` (a robot: `x = (q - q*, qd)`); `/control/u`,
/// `/cost/phi`, `/cost/decrease`, `/cost/mu_l` and `/terminal/level` are used when present.
pub fn trace_from_recording(path: &Path) -> Result<(Vec<TraceRecord>, PlotMeta), PlotError> {
    let summary = read_recording(path).map_err(|e| PlotError::Recording {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    from_summary(&summary, path)
}

/// The series of `entity` in instance order: `(name, series)`.
fn children<'a>(s: &'a RecordingSummary, entity: &str) -> Vec<(String, &'a [(i64, f64)])> {
    s.series_of(entity)
        .into_iter()
        .map(|(n, series)| (n.to_string(), series))
        .collect()
}

fn at(series: &[(i64, f64)], k: i64) -> Option<f64> {
    series
        .binary_search_by_key(&k, |&(kk, _)| kk)
        .ok()
        .and_then(|i| series.get(i))
        .map(|&(_, v)| v)
}

fn limit(s: &RecordingSummary, path: &str) -> Option<f64> {
    s.scalar_series(path)?.first().map(|&(_, v)| v)
}

/// The limits of the series `names` of `entities` (their `lower` and `upper` lines).
fn bounds(s: &RecordingSummary, entities: &[&str], names: &[String]) -> Vec<Bound> {
    let side = |n: &str, side: &str| {
        entities
            .iter()
            .find_map(|e| limit(s, &entity_of(e, &[side, n])))
    };
    let b: Vec<Bound> = names
        .iter()
        .map(|n| {
            Bound::new(
                side(n, "lower").unwrap_or(f64::NEG_INFINITY),
                side(n, "upper").unwrap_or(f64::INFINITY),
            )
        })
        .collect();
    if b.iter()
        .all(|b| !b.lower.is_finite() && !b.upper.is_finite())
    {
        Vec::new()
    } else {
        b
    }
}

fn from_summary(
    s: &RecordingSummary,
    path: &Path,
) -> Result<(Vec<TraceRecord>, PlotMeta), PlotError> {
    let missing = |what: &str| PlotError::Recording {
        path: path.to_path_buf(),
        message: format!("no {what} series (was it written by feasible-record?)"),
    };
    let modes = s
        .modes()
        .ok_or_else(|| missing("/mode/code and /mode/text"))?;
    let mut state_entities = vec!["/state/x"];
    let mut states = children(s, "/state/x");
    if states.is_empty() {
        state_entities = vec!["/state/q_err", "/state/qd"];
        states = children(s, "/state/q_err");
        states.extend(children(s, "/state/qd"));
    }
    if states.is_empty() {
        return Err(missing("/state/x (or /state/q_err and /state/qd)"));
    }
    let inputs = children(s, "/control/u");
    let extra: BTreeMap<&str, &[(i64, f64)]> = [
        "/cost/phi",
        "/cost/decrease",
        "/cost/mu_l",
        "/terminal/level",
    ]
    .into_iter()
    .filter_map(|p| Some((p, s.scalar_series(p)?)))
    .collect();
    let get = |p: &str, k: i64| extra.get(p).and_then(|series| at(series, k));

    let mut trace = Vec::with_capacity(modes.len());
    for (k, word) in &modes {
        let mode = word.parse::<StepMode>().map_err(|_| PlotError::Recording {
            path: path.to_path_buf(),
            message: format!("/mode/text at step {k}: unknown mode `{word}`"),
        })?;
        let kk = u64::try_from(*k).map_err(|_| PlotError::Recording {
            path: path.to_path_buf(),
            message: format!("/mode/text: negative step {k}"),
        })?;
        let value = |series: &[(i64, f64)]| at(series, *k).unwrap_or(f64::NAN);
        let mut r = TraceRecord::new(
            kk,
            kk as f64,
            states.iter().map(|(_, series)| value(series)).collect(),
            inputs.iter().map(|(_, series)| value(series)).collect(),
            mode,
        );
        r.phi = get("/cost/phi", *k);
        r.decrease = get("/cost/decrease", *k);
        r.mu_l = get("/cost/mu_l", *k);
        r.terminal_level = get("/terminal/level", *k);
        trace.push(r);
    }
    if trace.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            what: "the recording has no control steps".into(),
        });
    }
    let state_names: Vec<String> = states.iter().map(|(n, _)| n.clone()).collect();
    let input_names: Vec<String> = inputs.iter().map(|(n, _)| n.clone()).collect();
    let meta = PlotMeta {
        title: s.application_id.clone(),
        x_bounds: bounds(s, &state_entities, &state_names),
        u_bounds: bounds(s, &["/control/u"], &input_names),
        state_names,
        input_names,
        time_label: Some("step k".into()),
        ..PlotMeta::default()
    };
    Ok((trace, meta))
}
