//! The per-step trace (`--trace PATH.jsonl`): one JSON object per control step, a
//! [`TraceRecord`] (its format is in [`feasible_vocab::trace`]).

use std::io::Write;
use std::path::{Path, PathBuf};

use feasible_mpc::StepReport;
use feasible_vocab::TraceRecord;

use crate::error::RunError;

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The trace record of a controller report (`n` states, `m` inputs: the plan's rows).
/// Non-finite figures (e.g. `phi` in mode `local`, `decrease` at step 0) become `None`.
pub fn report_record(
    k: u64,
    t: f64,
    x: &[f64],
    r: &StepReport,
    terminal_level: f64,
    n: usize,
    m: usize,
) -> TraceRecord {
    let plan_u = if m == 0 {
        Vec::new()
    } else {
        r.plan.chunks(m).map(<[f64]>::to_vec).collect()
    };
    let plan_x = if n == 0 {
        Vec::new()
    } else {
        r.predicted.chunks(n).map(<[f64]>::to_vec).collect()
    };
    TraceRecord {
        u: r.control.clone(),
        phi: finite(r.phi),
        plan_u,
        plan_x,
        decrease: finite(r.decrease),
        mu_l: finite(r.mu_l),
        terminal_level: finite(terminal_level),
        plan_terminal_level: finite(r.terminal_level),
        certificate: r.certificate,
        ..TraceRecord::new(k, t, x.to_vec(), Vec::new(), r.mode)
    }
}

/// `rec` with the outcome's measured joints, target and steady state (robots) and its
/// model error.
pub fn with_joints(
    mut rec: TraceRecord,
    out: &crate::setup::ControlOutcome,
    robot: bool,
) -> TraceRecord {
    if robot {
        rec.q = out.q.clone();
        rec.qd = out.qd.clone();
        rec.target = out.target.clone();
        rec.steady_state = out.steady_state.clone();
    }
    rec.model_error = finite(out.model_error);
    rec
}

/// Writes trace records as JSON lines, flushed every line (a killed run keeps what it wrote).
pub struct TraceWriter {
    path: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
}

impl TraceWriter {
    /// Create (truncate) the file; missing parent folders are created.
    pub fn create(path: &Path) -> Result<Self, RunError> {
        let io = |source| RunError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = std::fs::File::create(path).map_err(io)?;
        Ok(TraceWriter {
            path: path.to_path_buf(),
            file: std::io::BufWriter::new(file),
        })
    }

    /// Opens `path` to append records after those already in it (created if missing):
    /// a restarted controller continues its predecessor's trace.
    pub fn append(path: &Path) -> Result<Self, RunError> {
        let io = |source| RunError::Io {
            path: path.to_path_buf(),
            source,
        };
        // A predecessor killed mid-write may have left half a line: cut it off.
        if let Ok(text) = std::fs::read(path) {
            let complete = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            if complete < text.len() {
                std::fs::OpenOptions::new()
                    .write(true)
                    .open(path)
                    .and_then(|f| f.set_len(complete as u64))
                    .map_err(io)?;
            }
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        Ok(TraceWriter {
            path: path.to_path_buf(),
            file: std::io::BufWriter::new(file),
        })
    }

    /// Append one record.
    pub fn write(&mut self, r: &TraceRecord) -> Result<(), RunError> {
        let io = |source| RunError::Io {
            path: self.path.clone(),
            source,
        };
        serde_json::to_writer(&mut self.file, r).map_err(|e| io(std::io::Error::other(e)))?;
        self.file.write_all(b"\n").map_err(io)?;
        self.file.flush().map_err(io)
    }
}
