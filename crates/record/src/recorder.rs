//! The writer: plain per-step samples in, a rerun `.rrd` file out.
//!
//! Rows are collected per entity and written as one rerun chunk per entity every
//! [`RecorderOptions::flush_every_steps`] steps or [`RecorderOptions::max_flush_interval`]
//! of wall time, whichever comes first (and on events, `flush` and `finish`). Each
//! chunk is encoded and handed to the kernel with one `write` before the next is built, so
//! a process that is killed loses at most the rows since the last flush and the file still
//! decodes up to there.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use re_chunk::{Chunk, ChunkBuilder, RowId};
use re_log_encoding::{Encoder, EncodingOptions};
use re_log_types::{
    ApplicationId, EntityPath, LogMsg, SetStoreInfo, StoreId, StoreInfo, StoreKind, StoreSource,
    TimeCell, TimePoint,
};
use re_sdk_types::AsComponents;
use re_sdk_types::archetypes::{LineStrips3D, Scalars, TextLog};

use crate::error::RecordError;
use crate::sample::{EventLevel, Interval, RunMeta, StepSample};
use crate::schema::{TIMELINE_SIM_TIME, TIMELINE_STEP, entity_path};

mod meta_view;
mod robot_view;

use robot_view::{RobotModel, skeleton, transform};

/// How often the recorder writes.
///
/// Every flush writes one rerun chunk per entity (about 1 kB and 0.1 ms each, ~100 entities
/// for a 7-joint arm), so flushing every step costs ~100 kB per step; the default keeps a
/// 1000-step arm run at a few MB while a killed process loses at most 20 steps or 0.5 s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Write the collected rows after this many steps (1 = after every step). Clamped to
    /// at least 1.
    pub flush_every_steps: u32,
    /// Also write when this much wall time passed since the last write (checked at each
    /// step); `None`: steps only (deterministic file layout, used by tests).
    pub max_flush_interval: Option<Duration>,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            flush_every_steps: 20,
            max_flush_interval: Some(Duration::from_millis(500)),
        }
    }
}

/// Limit lines are re-drawn at a flush only when this many steps passed since they were
/// last drawn (they are always drawn at the first and the last step).
const BOUND_LINE_EVERY_STEPS: u64 = 100;

/// A named scalar series with precomputed entity paths.
struct Series {
    path: EntityPath,
    bounds: Option<(EntityPath, f64, EntityPath, f64)>,
}

/// Writes one run to a rerun `.rrd` file.
pub struct Recorder {
    path: PathBuf,
    encoder: Option<Encoder<File>>,
    store_id: StoreId,
    options: RecorderOptions,
    q: Vec<Series>,
    qd: Vec<Series>,
    x: Vec<Series>,
    u: Vec<Series>,
    disturbance: Vec<Series>,
    parameters: Vec<Series>,
    fixed: FixedPaths,
    robot: Option<RobotModel>,
    pending: BTreeMap<EntityPath, ChunkBuilder>,
    steps_logged: u64,
    steps_since_flush: u32,
    last_flush: Instant,
    /// Steps logged when the limit lines were last drawn.
    bounds_drawn_at: u64,
    /// Time point of the last step and whether the bound lines were drawn at it.
    last_step: Option<(TimePoint, bool)>,
    /// Whether any step carried a terminal level (then the boundary line is drawn).
    terminal_seen: bool,
}

/// Entity paths that do not depend on names.
struct FixedPaths {
    phi: EntityPath,
    decrease: EntityPath,
    mu_l: EntityPath,
    terminal_level: EntityPath,
    terminal_boundary: EntityPath,
    mode_code: EntityPath,
    mode_text: EntityPath,
    status_code: EntityPath,
    status_text: EntityPath,
    solve_time: EntityPath,
    events: EntityPath,
    skeleton: EntityPath,
}

impl FixedPaths {
    fn new() -> Self {
        Self {
            phi: entity_path(&["cost", "phi"]),
            decrease: entity_path(&["cost", "decrease"]),
            mu_l: entity_path(&["cost", "mu_l"]),
            terminal_level: entity_path(&["terminal", "level"]),
            terminal_boundary: entity_path(&["terminal", "boundary"]),
            mode_code: entity_path(&["mode", "code"]),
            mode_text: entity_path(&["mode", "text"]),
            status_code: entity_path(&["status", "code"]),
            status_text: entity_path(&["status", "text"]),
            solve_time: entity_path(&["solver", "time_us"]),
            events: entity_path(&["events"]),
            skeleton: entity_path(&["robot", "skeleton"]),
        }
    }
}

const BOUND_COLOR: (u8, u8, u8) = (200, 40, 40);

fn check_names(path: &Path, field: &'static str, names: &[String]) -> Result<(), RecordError> {
    for (i, name) in names.iter().enumerate() {
        let bad = |fault| RecordError::BadName {
            path: path.to_path_buf(),
            field,
            name: name.clone(),
            fault,
        };
        if name.is_empty() {
            return Err(bad("empty"));
        }
        if names.iter().take(i).any(|n| n == name) {
            return Err(bad("repeated"));
        }
    }
    Ok(())
}

fn make_series(
    path: &Path,
    prefix: &[&str],
    names: &[String],
    names_field: &'static str,
    bounds: &[Interval],
    bounds_field: &'static str,
) -> Result<Vec<Series>, RecordError> {
    check_names(path, names_field, names)?;
    if !bounds.is_empty() && bounds.len() != names.len() {
        return Err(RecordError::Dimension {
            path: path.to_path_buf(),
            k: 0,
            field: bounds_field,
            names: names_field,
            got: bounds.len(),
            expected: names.len(),
        });
    }
    Ok(names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mut parts: Vec<&str> = prefix.to_vec();
            parts.push(name);
            let series_path = entity_path(&parts);
            let bounds = bounds.get(i).and_then(|b| {
                (b.lower.is_finite() || b.upper.is_finite()).then(|| {
                    let mut lo = parts.clone();
                    lo.push("lower");
                    let mut hi = parts.clone();
                    hi.push("upper");
                    (entity_path(&lo), b.lower, entity_path(&hi), b.upper)
                })
            });
            Series {
                path: series_path,
                bounds,
            }
        })
        .collect())
}

impl Recorder {
    /// Creates (truncates) the recording at `path` with default options and logs `meta`.
    /// Missing parent folders are created.
    pub fn create(path: &Path, meta: &RunMeta) -> Result<Self, RecordError> {
        Self::create_with(path, meta, RecorderOptions::default())
    }

    /// [`Recorder::create`] with explicit options.
    pub fn create_with(
        path: &Path,
        meta: &RunMeta,
        options: RecorderOptions,
    ) -> Result<Self, RecordError> {
        let q = make_series(
            path,
            &["state", "q"],
            &meta.joint_names,
            "joint_names",
            &meta.q_bounds,
            "q_bounds",
        )?;
        let qd = make_series(
            path,
            &["state", "qd"],
            &meta.joint_names,
            "joint_names",
            &meta.qd_bounds,
            "qd_bounds",
        )?;
        let x = make_series(
            path,
            &["state", "x"],
            &meta.state_names,
            "state_names",
            &meta.x_bounds,
            "x_bounds",
        )?;
        let u = make_series(
            path,
            &["control", "u"],
            &meta.input_names,
            "input_names",
            &meta.u_bounds,
            "u_bounds",
        )?;
        let disturbance = make_series(
            path,
            &["disturbance"],
            &meta.disturbance_names,
            "disturbance_names",
            &[],
            "",
        )?;
        let parameters = make_series(
            path,
            &["parameters"],
            &meta.parameter_names,
            "parameter_names",
            &[],
            "",
        )?;
        if let Some(mu) = meta.mu
            && !mu.is_finite()
        {
            return Err(RecordError::NotFinite {
                path: path.to_path_buf(),
                field: "RunMeta.mu",
                value: mu,
                at: String::new(),
            });
        }

        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|source| RecordError::CreateDir {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let encoder = Encoder::new_eager(
            re_build_info::CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            file,
        )
        .map_err(|source| RecordError::Write {
            path: path.to_path_buf(),
            what: "stream header".into(),
            source: Box::new(source),
        })?;

        let app_id = if meta.scenario.is_empty() {
            ApplicationId::from_static_str("feasible")
        } else {
            ApplicationId::new_or_unknown(meta.scenario.clone())
        };
        let store_id = StoreId::random(StoreKind::Recording, app_id);
        let mut recorder = Self {
            path: path.to_path_buf(),
            encoder: Some(encoder),
            store_id,
            options: RecorderOptions {
                flush_every_steps: options.flush_every_steps.max(1),
                max_flush_interval: options.max_flush_interval,
            },
            q,
            qd,
            x,
            u,
            disturbance,
            parameters,
            fixed: FixedPaths::new(),
            robot: None,
            pending: BTreeMap::new(),
            steps_logged: 0,
            steps_since_flush: 0,
            last_flush: Instant::now(),
            bounds_drawn_at: 0,
            last_step: None,
            terminal_seen: false,
        };
        recorder.write_msg(
            LogMsg::SetStoreInfo(SetStoreInfo {
                row_id: *RowId::new(),
                info: StoreInfo::new(
                    recorder.store_id.clone(),
                    StoreSource::Other("feasible-record".into()),
                ),
            }),
            "store info",
        )?;
        recorder.log_meta(meta)?;
        recorder.flush()?;
        Ok(recorder)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Steps logged so far.
    pub fn steps_logged(&self) -> u64 {
        self.steps_logged
    }

    fn time_point(&self, k: u64, t: f64, field: &'static str) -> Result<TimePoint, RecordError> {
        if !t.is_finite() {
            return Err(RecordError::NotFinite {
                path: self.path.clone(),
                field,
                value: t,
                at: format!(" at step {k}"),
            });
        }
        let seq = i64::try_from(k).unwrap_or(i64::MAX);
        let nanos = (t * 1e9).round() as i64;
        Ok(TimePoint::default()
            .with_index(TIMELINE_STEP, TimeCell::from_sequence(seq))
            .with_index(TIMELINE_SIM_TIME, TimeCell::from_duration_nanos(nanos)))
    }

    fn check_len(
        &self,
        k: u64,
        field: &'static str,
        names: &'static str,
        got: usize,
        expected: usize,
    ) -> Result<(), RecordError> {
        if got == expected || got == 0 {
            Ok(())
        } else {
            Err(RecordError::Dimension {
                path: self.path.clone(),
                k,
                field,
                names,
                got,
                expected,
            })
        }
    }

    /// Logs one control step. A slice that is empty is skipped; otherwise it must match
    /// the names given in [`RunMeta`].
    pub fn log_step(&mut self, s: &StepSample<'_>) -> Result<(), RecordError> {
        self.ensure_open()?;
        let k = s.k;
        self.check_len(k, "q", "joint_names", s.q.len(), self.q.len())?;
        self.check_len(k, "qd", "joint_names", s.qd.len(), self.qd.len())?;
        self.check_len(k, "x", "state_names", s.x.len(), self.x.len())?;
        self.check_len(k, "u", "input_names", s.u.len(), self.u.len())?;
        self.check_len(
            k,
            "disturbance",
            "disturbance_names",
            s.disturbance.len(),
            self.disturbance.len(),
        )?;
        self.check_len(
            k,
            "parameters",
            "parameter_names",
            s.parameters.len(),
            self.parameters.len(),
        )?;
        if !s.link_poses.is_empty() {
            match &self.robot {
                Some(robot) => self.check_poses(robot, s.link_poses, "link_poses", k)?,
                None => {
                    return Err(RecordError::NoRobotModel {
                        path: self.path.clone(),
                    });
                }
            }
        }
        let tp = self.time_point(k, s.t, "StepSample.t")?;

        self.steps_since_flush += 1;
        let flush_due = self.steps_since_flush >= self.options.flush_every_steps
            || self
                .options
                .max_flush_interval
                .is_some_and(|dt| self.last_flush.elapsed() >= dt);
        let draw_bounds = self.steps_logged == 0
            || (flush_due && self.steps_logged - self.bounds_drawn_at >= BOUND_LINE_EVERY_STEPS);
        if draw_bounds {
            self.bounds_drawn_at = self.steps_logged;
        }

        let mut rows: Vec<(EntityPath, f64)> = Vec::new();
        for (series, values) in [
            (&self.q, s.q),
            (&self.qd, s.qd),
            (&self.x, s.x),
            (&self.u, s.u),
            (&self.disturbance, s.disturbance),
            (&self.parameters, s.parameters),
        ] {
            for (ser, v) in series.iter().zip(values) {
                rows.push((ser.path.clone(), *v));
                if draw_bounds && let Some((lo, lv, hi, hv)) = &ser.bounds {
                    if lv.is_finite() {
                        rows.push((lo.clone(), *lv));
                    }
                    if hv.is_finite() {
                        rows.push((hi.clone(), *hv));
                    }
                }
            }
        }
        let f = &self.fixed;
        for (p, v) in [
            (&f.phi, s.phi),
            (&f.decrease, s.decrease),
            (&f.mu_l, s.mu_l),
            (&f.terminal_level, s.terminal_level),
            (&f.solve_time, s.solve_time_us),
        ] {
            if let Some(v) = v {
                rows.push((p.clone(), v));
            }
        }
        if s.terminal_level.is_some() && (draw_bounds || !self.terminal_seen) {
            self.terminal_seen = true;
            rows.push((f.terminal_boundary.clone(), 1.0));
        }
        rows.push((f.mode_code.clone(), s.mode_code as f64));
        if !s.status.is_empty() {
            rows.push((f.status_code.clone(), s.status_code as f64));
        }
        let mode_text = f.mode_text.clone();
        let status_text = f.status_text.clone();
        let skeleton_path = f.skeleton.clone();

        for (p, v) in rows {
            self.push_row(&p, &tp, &Scalars::single(v));
        }
        if !s.mode.is_empty() {
            self.push_row(&mode_text, &tp, &TextLog::new(s.mode));
        }
        if !s.status.is_empty() {
            self.push_row(&status_text, &tp, &TextLog::new(s.status));
        }
        if !s.link_poses.is_empty()
            && let Some(robot) = self.robot.take()
        {
            for (path, pose) in robot.link_paths.iter().zip(s.link_poses) {
                self.push_row(path, &tp, &transform(pose));
            }
            let strips = skeleton(&robot, s.link_poses);
            self.push_row(&skeleton_path, &tp, &LineStrips3D::new(strips));
            self.robot = Some(robot);
        }

        self.steps_logged += 1;
        self.last_step = Some((tp, draw_bounds));
        if flush_due {
            self.flush()?;
        }
        Ok(())
    }

    /// Logs a text event at step `k`, time `t` on the `events` entity, and flushes.
    pub fn log_event(
        &mut self,
        k: u64,
        t: f64,
        text: &str,
        level: EventLevel,
    ) -> Result<(), RecordError> {
        self.ensure_open()?;
        let tp = self.time_point(k, t, "log_event t")?;
        let path = self.fixed.events.clone();
        self.push_row(&path, &tp, &TextLog::new(text).with_level(level.as_str()));
        self.flush()
    }

    fn push_row(&mut self, path: &EntityPath, tp: &TimePoint, archetype: &dyn AsComponents) {
        let builder = self
            .pending
            .remove(path)
            .unwrap_or_else(|| Chunk::builder(path.clone()));
        self.pending.insert(
            path.clone(),
            builder.with_archetype(RowId::new(), tp.clone(), archetype),
        );
    }

    fn log_static(
        &mut self,
        path: &EntityPath,
        archetype: &dyn AsComponents,
    ) -> Result<(), RecordError> {
        self.ensure_open()?;
        let chunk = Chunk::builder(path.clone())
            .with_archetype(RowId::new(), TimePoint::default(), archetype)
            .build()
            .map_err(|source| self.chunk_error(path, source))?;
        self.write_chunk(&chunk)
    }

    fn chunk_error(&self, path: &EntityPath, source: re_chunk::ChunkError) -> RecordError {
        RecordError::Chunk {
            path: self.path.clone(),
            entity: path.to_string(),
            source: Box::new(source),
        }
    }

    fn write_chunk(&mut self, chunk: &Chunk) -> Result<(), RecordError> {
        let msg = chunk
            .to_arrow_msg()
            .map_err(|source| self.chunk_error(chunk.entity_path(), source))?;
        self.write_msg(
            LogMsg::ArrowMsg(self.store_id.clone(), msg),
            "data of an entity",
        )
    }

    fn write_msg(&mut self, msg: LogMsg, what: &str) -> Result<(), RecordError> {
        let Some(encoder) = self.encoder.as_mut() else {
            return Err(RecordError::Closed {
                path: self.path.clone(),
            });
        };
        if let Err(source) = encoder.append(&msg) {
            // A failed write leaves the stream in an unknown state: close it.
            if let Some(mut encoder) = self.encoder.take() {
                encoder.do_not_emit_footer();
            }
            return Err(RecordError::Write {
                path: self.path.clone(),
                what: what.into(),
                source: Box::new(source),
            });
        }
        Ok(())
    }

    fn ensure_open(&self) -> Result<(), RecordError> {
        if self.encoder.is_some() {
            Ok(())
        } else {
            Err(RecordError::Closed {
                path: self.path.clone(),
            })
        }
    }

    /// Writes every collected row to the file now.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.ensure_open()?;
        self.steps_since_flush = 0;
        self.last_flush = Instant::now();
        let pending = std::mem::take(&mut self.pending);
        for (path, builder) in pending {
            let chunk = builder
                .build()
                .map_err(|source| self.chunk_error(&path, source))?;
            self.write_chunk(&chunk)?;
        }
        if let Some(encoder) = self.encoder.as_mut() {
            encoder
                .flush_blocking()
                .map_err(|source| RecordError::Write {
                    path: self.path.clone(),
                    what: "flush".into(),
                    source: Box::new(source),
                })?;
        }
        Ok(())
    }

    /// Writes what is pending, closes the stream (end marker and footer), syncs the file
    /// to disk and returns its path. Call it on completion and on Ctrl-C.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.finish_inner()?;
        Ok(self.path.clone())
    }

    fn finish_inner(&mut self) -> Result<(), RecordError> {
        self.ensure_open()?;
        // Extend the bound lines to the last step.
        if let Some((tp, false)) = self.last_step.take() {
            let mut rows = Vec::new();
            for series in [&self.q, &self.qd, &self.x, &self.u] {
                for s in series {
                    if let Some((lo, lv, hi, hv)) = &s.bounds {
                        if lv.is_finite() {
                            rows.push((lo.clone(), *lv));
                        }
                        if hv.is_finite() {
                            rows.push((hi.clone(), *hv));
                        }
                    }
                }
            }
            if self.terminal_seen {
                rows.push((self.fixed.terminal_boundary.clone(), 1.0));
            }
            for (p, v) in rows {
                self.push_row(&p, &tp, &Scalars::single(v));
            }
        }
        self.flush()?;
        let Some(mut encoder) = self.encoder.take() else {
            return Err(RecordError::Closed {
                path: self.path.clone(),
            });
        };
        let write_err = |what: &str, source| RecordError::Write {
            path: self.path.clone(),
            what: what.into(),
            source: Box::new(source),
        };
        encoder
            .finish()
            .map_err(|e| write_err("end of stream", e))?;
        let file = encoder
            .into_inner()
            .map_err(|e| write_err("end of stream", e))?;
        file.sync_all().map_err(|e| RecordError::Write {
            path: self.path.clone(),
            what: "sync to disk".into(),
            source: Box::new(re_log_encoding::EncodeError::Write(e)),
        })?;
        Ok(())
    }
}

impl Drop for Recorder {
    /// Dropping without [`Recorder::finish`] still writes what is pending and closes the
    /// stream (best effort, errors are lost). A killed process skips this; the file then
    /// ends at the last flush and still decodes.
    fn drop(&mut self) {
        if self.encoder.is_some() {
            let _ = self.finish_inner();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorder_can_move_to_another_thread() {
        // The recorder role may hand the recorder to a signal-handling thread.
        fn assert_send<T: Send>() {}
        assert_send::<Recorder>();
    }

    #[test]
    fn default_options_bound_the_loss_of_a_kill() {
        let o = RecorderOptions::default();
        assert_eq!(o.flush_every_steps, 20);
        assert_eq!(o.max_flush_interval, Some(Duration::from_millis(500)));
    }
}
