//! The summary a run of three processes leaves: the recorder's [`RunSummary`], or what
//! the plant knows when the recorder was lost before it wrote one, together with what
//! the supervisor saw (a signal, a lost recorder) and, in real time, the plant's figures.

use std::path::PathBuf;

use feasible_scenario::RunSummary;
use serde::ser::Error as _;
use serde::{Serialize, Serializer};
use serde_json::Value;

use crate::realtime::PlantReport;

/// The summary of a supervised run (`sim-loop --summary-json`). Its keys are those of
/// its parts, flattened into one object.
#[derive(Debug, Clone, Serialize)]
pub struct SupervisedSummary {
    /// The recorder's summary, or the plant's side of the run without it.
    #[serde(flatten)]
    pub body: SummaryBody,
    /// The termination signal the supervisor received (`SIGINT`, `SIGTERM`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<&'static str>,
    /// The recorder role failed: the recording and the summary may be cut short. The key
    /// is present only when it is `true`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub recorder_lost: bool,
    /// A real-time run's plant report (none in lockstep).
    #[serde(flatten)]
    pub plant: Option<PlantFigures>,
}

/// What the summary is made of.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum SummaryBody {
    /// The summary the recorder wrote.
    Recorded(Box<RunSummary>),
    /// The recorder was lost before it wrote a summary: what is known from the plant.
    PlantSide(PlantSide),
}

/// The part of a summary known without the recorder.
#[derive(Debug, Clone, Serialize)]
pub struct PlantSide {
    /// Scenario name.
    pub scenario: String,
    /// Control periods the plant completed (0 without its report).
    pub steps: u64,
    /// Simulated time of those periods, seconds.
    pub duration_s: f64,
    /// The plant's kind.
    pub plant: String,
    /// The recording's path (cut short).
    pub recording: PathBuf,
}

impl SupervisedSummary {
    /// The recorder's summary, if it wrote one.
    pub fn recorded(&self) -> Option<&RunSummary> {
        match &self.body {
            SummaryBody::Recorded(s) => Some(s.as_ref()),
            SummaryBody::PlantSide(_) => None,
        }
    }

    /// The summary as pretty-printed JSON (no final newline).
    ///
    /// It goes through a `serde_json::Value`, whose objects order their keys
    /// alphabetically: the summary's file has always had its keys in that order at every
    /// level, and keeps it.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_value(self).and_then(|v| serde_json::to_string_pretty(&v))
    }
}

/// A [`PlantReport`] without its `steps`, for the summary: the summary's `steps` are
/// the steps recorded, which the plant's count must not replace. Every other key of the
/// report is written as the report writes it, so that a field added to the report is in
/// the summary too without being listed twice.
#[derive(Debug, Clone)]
pub struct PlantFigures(PlantReport);

impl From<PlantReport> for PlantFigures {
    fn from(r: PlantReport) -> PlantFigures {
        PlantFigures(r)
    }
}

impl Serialize for PlantFigures {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut figures = serde_json::to_value(&self.0).map_err(S::Error::custom)?;
        if let Value::Object(keys) = &mut figures {
            keys.remove("steps");
        }
        figures.serialize(serializer)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use feasible_scenario::ModeCounts;

    use super::*;

    /// The reference text: the recorder's file read as a JSON value, the supervisor's
    /// keys and the real-time plant's report (but its `steps`) inserted into it.
    fn inserted(
        mut v: Value,
        interrupted: Option<&str>,
        recorder_lost: bool,
        plant: Option<&PlantReport>,
    ) -> String {
        let Value::Object(o) = &mut v else {
            panic!("a summary is an object");
        };
        if let Some(signal) = interrupted {
            o.insert("interrupted".into(), Value::from(signal));
        }
        if recorder_lost {
            o.insert("recorder_lost".into(), Value::Bool(true));
        }
        if let Some(r) = plant.filter(|r| r.realtime)
            && let Ok(Value::Object(extra)) = serde_json::to_value(r)
        {
            for (k, v) in extra {
                if k != "steps" {
                    o.insert(k, v);
                }
            }
        }
        serde_json::to_string_pretty(&v).unwrap()
    }

    fn recorded() -> RunSummary {
        RunSummary {
            scenario: "reach".into(),
            steps: 40,
            steps_expected: 50,
            recording_lost_steps: 10,
            duration_s: 0.4,
            entered_terminal_set_at_s: Some(0.123_456_789),
            final_state_norm: f64::INFINITY,
            max_state_violation: f64::NAN,
            max_input_violation: 1e-7,
            counts: ModeCounts {
                local: 3,
                ..ModeCounts::default()
            },
            failure_times_s: vec![0.1, f64::NEG_INFINITY],
            recording: Some("out/run.rrd".into()),
            plant: "rapier".into(),
            robot: Some("arm7".into()),
            tracking_error_rms: Some(0.25),
            ..RunSummary::default()
        }
    }

    fn realtime_report() -> PlantReport {
        let mut r = PlantReport {
            realtime: true,
            steps: 47,
            plant_rate_hz: 1000.0,
            control_rate_hz: 100.0,
            fallback_steps: 2,
            first_fallback_step: Some(30),
            fallback: "brake".into(),
            controller_rejoined_at_steps: vec![33],
            work_off_cpu_ms: 0.5,
            ..PlantReport::default()
        };
        r.scheduling.insert("plant".into(), "fifo:80 core 0".into());
        r.loop_latency_us.p99 = 123.5;
        r.os.steal_ms = Some(1.5);
        r
    }

    fn typed(
        body: SummaryBody,
        interrupted: Option<&'static str>,
        lost: bool,
        plant: Option<&PlantReport>,
    ) -> String {
        SupervisedSummary {
            body,
            interrupted,
            recorder_lost: lost,
            plant: plant
                .filter(|r| r.realtime)
                .cloned()
                .map(PlantFigures::from),
        }
        .to_json()
        .unwrap()
    }

    #[test]
    fn a_recorded_summary_has_the_keys_and_the_text_of_the_inserted_one() {
        let file = serde_json::to_string_pretty(&recorded()).unwrap();
        let rt = realtime_report();
        let lockstep = PlantReport::default();
        for (interrupted, lost, plant) in [
            (Some("SIGINT"), false, Some(&rt)),
            (None, true, Some(&rt)),
            (Some("SIGTERM"), true, Some(&lockstep)),
            (None, false, None),
        ] {
            let value: Value = serde_json::from_str(&file).unwrap();
            let summary: RunSummary = serde_json::from_str(&file).unwrap();
            assert_eq!(
                typed(
                    SummaryBody::Recorded(Box::new(summary)),
                    interrupted,
                    lost,
                    plant
                ),
                inserted(value, interrupted, lost, plant),
                "interrupted {interrupted:?}, recorder lost {lost}"
            );
        }
    }

    #[test]
    fn a_summary_without_the_recorder_has_the_plants_side() {
        let rt = realtime_report();
        let side = PlantSide {
            scenario: "reach".into(),
            steps: rt.steps,
            duration_s: rt.steps as f64 * 0.01,
            plant: "analytic".into(),
            recording: "out/run.rrd".into(),
        };
        let value = serde_json::json!({
            "scenario": "reach",
            "steps": rt.steps,
            "duration_s": rt.steps as f64 * 0.01,
            "plant": "analytic",
            "recording": "out/run.rrd",
        });
        assert_eq!(
            typed(SummaryBody::PlantSide(side), None, true, Some(&rt)),
            inserted(value, None, true, Some(&rt))
        );
    }
}
