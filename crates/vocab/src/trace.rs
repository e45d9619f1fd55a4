//! The trace written by `sim-loop --trace PATH.jsonl`: one JSON object per control step,
//! one step per line.
//!
//! ```text
//! {"k":0,"t":0.0,"x":[1.0,1.0],"u":[-0.5],"mode":"restarted","phi":12.3,
//!  "plan_u":[[-0.5],[-0.5],...],"plan_x":[[1.0,1.0],...],"decrease":null,"mu_l":null,
//!  "terminal_level":4.1,"plan_terminal_level":0.9,"certificate":false,"q":[],"qd":[],
//!  "target":[],"steady_state":[],"model_error":null}
//! ```
//!
//! The writer writes every key, in this order. A reader needs only `k` (step index), `t`
//! (seconds), `x` (controller state), `u` (applied input) and `mode` ([`StepMode`]'s
//! words); the others default to "not given" (`null`, `[]`, `false`), and `plan_u`,
//! `plan_x` may be nested per stage or flat (stage-major). Keys not listed are ignored, so
//! the writer may add fields. `null` stands for a number that is not finite (serde_json
//! writes NaN as `null`): in `x`, `u` and the plans it reads as NaN; in the optional
//! scalars it means "not given".

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::StepMode;

/// One control step of a trace.
///
/// Coordinates are the controller's (`x = (q - q*, qd)`, `u = tau - g(q*)` for a robot
/// regulator). Non-finite numbers (e.g. `phi` in mode `local`, `decrease` at step 0) are
/// written `null`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "Line")]
pub struct TraceRecord {
    /// Step index `k`.
    pub k: u64,
    /// Simulated time `t_k` in seconds.
    pub t: f64,
    /// The state the controller planned from: the measured `x_k`, or with `[controller]
    /// compute_delay = "one-period"` its one-period prediction of `x_k`.
    pub x: Vec<f64>,
    /// The applied input `u_k` (controller coordinates), held until `t_{k+1}`.
    pub u: Vec<f64>,
    /// What the step did.
    pub mode: StepMode,
    /// Plan cost `phi(x_k, pi_k)`.
    pub phi: Option<f64>,
    /// Planned inputs `v_0 .. v_{N-1}` (`N x m`; empty: no plan).
    pub plan_u: Vec<Vec<f64>>,
    /// Predicted states `x_0 .. x_N` on the prediction model (`N+1 x n`; empty: no plan).
    pub plan_x: Vec<Vec<f64>>,
    /// Achieved decrease `phi_{k-1} - phi_k`.
    pub decrease: Option<f64>,
    /// Required decrease `mu L(x_{k-1}, u_{k-1})`.
    pub mu_l: Option<f64>,
    /// Terminal level of the current state `x_k`, e.g. `x_k' P x_k / alpha` (inside `W`
    /// when `<= 1`; `||x_k||_inf` for classical MPC).
    pub terminal_level: Option<f64>,
    /// Terminal level of the plan's `x_N` as the controller reported it.
    pub plan_terminal_level: Option<f64>,
    /// The controller's certificate flag (decrease met).
    pub certificate: bool,
    /// The measured joint positions, absolute (robots; empty otherwise).
    pub q: Vec<f64>,
    /// The measured joint velocities (robots; empty otherwise).
    pub qd: Vec<f64>,
    /// The active target joint position, absolute (a regulator's fixed `q*`; empty: none).
    pub target: Vec<f64>,
    /// The tracking plan's artificial steady state `q_s` (empty for the regulators).
    pub steady_state: Vec<f64>,
    /// The one-step model error `max_i |x_k - f(x_{k-1}, u_{k-1})|_i` (`None`: unknown).
    pub model_error: Option<f64>,
}

impl TraceRecord {
    /// A step with only the required fields; the others "not given".
    pub fn new(k: u64, t: f64, x: Vec<f64>, u: Vec<f64>, mode: StepMode) -> Self {
        TraceRecord {
            k,
            t,
            x,
            u,
            mode,
            phi: None,
            plan_u: Vec::new(),
            plan_x: Vec::new(),
            decrease: None,
            mu_l: None,
            terminal_level: None,
            plan_terminal_level: None,
            certificate: false,
            q: Vec::new(),
            qd: Vec::new(),
            target: Vec::new(),
            steady_state: Vec::new(),
            model_error: None,
        }
    }
}

/// A trace line as read: what [`TraceRecord`] is deserialized through, so that a reader
/// accepts the lenient forms (missing keys, `null` entries, flat plans) the module docs
/// allow while the record itself keeps one shape.
#[derive(Deserialize)]
struct Line {
    k: u64,
    t: f64,
    x: Vec<Option<f64>>,
    u: Vec<Option<f64>>,
    mode: StepMode,
    // Every optional key may be missing or `null` (the serde default of an `Option`).
    phi: Option<f64>,
    plan_u: Option<Plan>,
    plan_x: Option<Plan>,
    decrease: Option<f64>,
    mu_l: Option<f64>,
    terminal_level: Option<f64>,
    plan_terminal_level: Option<f64>,
    certificate: Option<bool>,
    q: Option<Vec<Option<f64>>>,
    qd: Option<Vec<Option<f64>>>,
    target: Option<Vec<Option<f64>>>,
    steady_state: Option<Vec<Option<f64>>>,
    model_error: Option<f64>,
}

/// A plan as written: per stage, or all stages concatenated.
#[derive(Deserialize)]
#[serde(untagged)]
enum Plan {
    Nested(Vec<Vec<Option<f64>>>),
    Flat(Vec<Option<f64>>),
}

fn numbers(v: Vec<Option<f64>>) -> Vec<f64> {
    v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()
}

/// An optional array: missing or `null` reads as empty ("not given").
fn optional_numbers(v: Option<Vec<Option<f64>>>) -> Vec<f64> {
    v.map(numbers).unwrap_or_default()
}

impl Plan {
    /// One row per stage; a flat plan is cut into rows of `width` (one row if `width` is 0,
    /// which no valid trace has, rather than dividing by it).
    fn rows(self, width: usize) -> Vec<Vec<f64>> {
        match self {
            Plan::Nested(rows) => rows.into_iter().map(numbers).collect(),
            Plan::Flat(flat) if flat.is_empty() => Vec::new(),
            Plan::Flat(flat) if width == 0 => vec![numbers(flat)],
            Plan::Flat(flat) => numbers(flat).chunks(width).map(<[f64]>::to_vec).collect(),
        }
    }
}

impl From<Line> for TraceRecord {
    fn from(l: Line) -> Self {
        let (n, m) = (l.x.len(), l.u.len());
        TraceRecord {
            k: l.k,
            t: l.t,
            x: numbers(l.x),
            u: numbers(l.u),
            mode: l.mode,
            phi: l.phi,
            plan_u: l.plan_u.map(|p| p.rows(m)).unwrap_or_default(),
            plan_x: l.plan_x.map(|p| p.rows(n)).unwrap_or_default(),
            decrease: l.decrease,
            mu_l: l.mu_l,
            terminal_level: l.terminal_level,
            plan_terminal_level: l.plan_terminal_level,
            certificate: l.certificate.unwrap_or(false),
            q: optional_numbers(l.q),
            qd: optional_numbers(l.qd),
            target: optional_numbers(l.target),
            steady_state: optional_numbers(l.steady_state),
            model_error: l.model_error,
        }
    }
}

/// A trace that could not be read or written. Every message names the file, and for a
/// bad line its 1-based number: `trace.jsonl:17: missing field `x``.
#[derive(Debug)]
pub enum TraceError {
    /// The file could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// A line is not valid JSON of a trace record.
    Parse {
        /// The file (or the name given to in-memory text).
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong (serde's message, without its own position).
        message: String,
    },
    /// The text holds no control step.
    Empty {
        /// The file (or the name given to in-memory text).
        path: PathBuf,
    },
    /// The file could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
}

impl fmt::Display for TraceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TraceError::Read { path, error } => {
                write!(f, "{}: cannot read: {error}", path.display())
            }
            TraceError::Parse {
                path,
                line,
                message,
            } => write!(f, "{}:{line}: {message}", path.display()),
            TraceError::Empty { path } => write!(
                f,
                "{}: the trace has no control steps (no JSON lines)",
                path.display()
            ),
            TraceError::Write { path, error } => {
                write!(f, "{}: cannot write: {error}", path.display())
            }
        }
    }
}

impl std::error::Error for TraceError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TraceError::Read { error, .. } | TraceError::Write { error, .. } => Some(error),
            TraceError::Parse { .. } | TraceError::Empty { .. } => None,
        }
    }
}

/// serde_json's message without its trailing ` at line L column C` (the caller names the
/// line of the file itself); the column is kept for syntax errors, where it helps.
pub fn json_message(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let bare = match text.rfind(" at line ") {
        Some(i) => text[..i].to_string(),
        None => text,
    };
    match e.classify() {
        serde_json::error::Category::Syntax | serde_json::error::Category::Eof => {
            format!("{bare} (column {})", e.column())
        }
        _ => bare,
    }
}

/// Reads a trace file (see the module docs for the format). An empty file is an error:
/// every run writes at least its first step.
pub fn read_trace(path: &Path) -> Result<Vec<TraceRecord>, TraceError> {
    let text = std::fs::read_to_string(path).map_err(|error| TraceError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    parse_trace(&text, path)
}

/// Parses trace text; `source` names it in messages. Blank lines are skipped.
pub fn parse_trace(text: &str, source: &Path) -> Result<Vec<TraceRecord>, TraceError> {
    let mut records = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let record: TraceRecord = serde_json::from_str(line).map_err(|e| TraceError::Parse {
            path: source.to_path_buf(),
            line: i + 1,
            message: json_message(&e),
        })?;
        records.push(record);
    }
    if records.is_empty() {
        return Err(TraceError::Empty {
            path: source.to_path_buf(),
        });
    }
    Ok(records)
}

/// Writes `trace` as JSON lines (the lines `sim-loop --trace` writes, which
/// [`read_trace`] reads).
pub fn write_trace(trace: &[TraceRecord], path: &Path) -> Result<(), TraceError> {
    let mut text = String::new();
    for r in trace {
        // A record holds numbers, strings and arrays only: serde_json cannot fail on it.
        if let Ok(line) = serde_json::to_string(r) {
            text.push_str(&line);
            text.push('\n');
        }
    }
    std::fs::write(path, text).map_err(|error| TraceError::Write {
        path: path.to_path_buf(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("trace.jsonl")
    }

    #[test]
    fn parses_required_and_optional_fields_and_ignores_extra_keys() {
        let text = concat!(
            r#"{"k":0,"t":0.0,"x":[1.0,1.0],"u":[-0.5],"mode":"restarted","phi":3.5,"#,
            r#""plan_u":[[-0.5],[0.1]],"plan_x":[1,1,0.5,1,0.2,0.5],"extra":{"a":1}}"#,
            "\n\n",
            r#"{"k":1,"t":1.0,"x":[0.5,null],"u":[0.1],"mode":"warm-start","decrease":null,"#,
            r#""plan_u":null,"target":null,"certificate":null}"#,
            "\n"
        );
        let tr = parse_trace(text, p()).unwrap_or_default();
        assert_eq!(tr.len(), 2);
        assert_eq!(tr[0].mode, StepMode::Restarted);
        assert_eq!(tr[0].phi, Some(3.5));
        assert_eq!(tr[0].plan_u, vec![vec![-0.5], vec![0.1]]);
        assert_eq!(
            tr[0].plan_x,
            vec![vec![1.0, 1.0], vec![0.5, 1.0], vec![0.2, 0.5]]
        );
        assert!(tr[1].x[1].is_nan());
        assert_eq!(tr[1].decrease, None);
        assert!(tr[1].plan_u.is_empty() && tr[1].target.is_empty());
    }

    #[test]
    fn errors_name_file_line_and_fault() {
        let text = "{\"k\":0,\"t\":0,\"x\":[1],\"u\":[0],\"mode\":\"local\"}\n{\"k\":1,\"t\":1,\"u\":[0],\"mode\":\"local\"}\n";
        let e = parse_trace(text, p())
            .map(|_| ())
            .err()
            .map(|e| e.to_string());
        assert_eq!(e.as_deref(), Some("trace.jsonl:2: missing field `x`"));

        let e = parse_trace("{\"k\":0,", p())
            .map(|_| ())
            .err()
            .map(|e| e.to_string());
        assert!(
            e.as_deref()
                .is_some_and(|e| e.starts_with("trace.jsonl:1: EOF while parsing")),
            "{e:?}"
        );

        let text = "{\"k\":0,\"t\":0,\"x\":[1],\"u\":[0],\"mode\":\"lokal\"}";
        let e = parse_trace(text, p())
            .map(|_| ())
            .err()
            .map(|e| e.to_string());
        assert!(
            e.as_deref()
                .is_some_and(|e| e.starts_with("trace.jsonl:1: unknown variant `lokal`")),
            "{e:?}"
        );

        let e = parse_trace("\n  \n", p())
            .map(|_| ())
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("trace.jsonl: the trace has no control steps (no JSON lines)")
        );
    }

    #[test]
    fn a_written_record_reads_back_and_keeps_the_key_order() {
        let mut r = TraceRecord::new(3, 0.3, vec![1.0, f64::NAN], vec![0.5], StepMode::Local);
        r.plan_u = vec![vec![0.5], vec![0.25]];
        r.target = vec![0.1];
        let line = serde_json::to_string(&r).unwrap_or_default();
        assert_eq!(
            line,
            concat!(
                r#"{"k":3,"t":0.3,"x":[1.0,null],"u":[0.5],"mode":"local","phi":null,"#,
                r#""plan_u":[[0.5],[0.25]],"plan_x":[],"decrease":null,"mu_l":null,"#,
                r#""terminal_level":null,"plan_terminal_level":null,"certificate":false,"#,
                r#""q":[],"qd":[],"target":[0.1],"steady_state":[],"model_error":null}"#
            )
        );
        let back = parse_trace(&line, p()).unwrap_or_default();
        assert_eq!(back.len(), 1);
        assert!(back[0].x[1].is_nan());
        assert_eq!(
            (back[0].plan_u.clone(), back[0].target.clone()),
            (r.plan_u, r.target)
        );
    }
}
