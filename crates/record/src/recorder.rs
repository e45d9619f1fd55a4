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
use re_sdk_types::archetypes::{Arrows3D, LineStrips3D, Scalars, TextLog};
use re_sdk_types::components::Color;

use crate::error::RecordError;
use crate::sample::{EventLevel, Interval, RunKind, RunMeta, StepSample};
use crate::schema::{TIMELINE_SIM_TIME, TIMELINE_STEP, entity_path};

mod blueprint;
mod meta_view;
mod robot_view;

use robot_view::{RobotModel, skeleton, transform};

/// How often the recorder writes.
///
/// Every flush writes one rerun chunk per entity that has rows (~25 entities for a 7-joint
/// arm: one per quantity, all joints in it), so the flush period is the chunk's row count.
/// rerun's own chunk batcher aims at chunks of a few hundred rows; the default writes every
/// 200 steps or 2 s of wall time, so a killed process loses at most that much.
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
            flush_every_steps: 200,
            max_flush_interval: Some(Duration::from_secs(2)),
        }
    }
}

/// Limit lines are re-drawn at a flush only when this many steps passed since they were
/// last drawn (they are always drawn at the first and the last step).
const BOUND_LINE_EVERY_STEPS: u64 = 100;

/// How a group's series are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Style {
    /// Lines between the samples.
    Line,
    /// Held from one sample to the next (an input over its period).
    Step,
    /// Markers only (a discrete-time state).
    Points,
}

/// A constant line (a limit, the terminal boundary): its values are re-logged at the
/// first and last step and every [`BOUND_LINE_EVERY_STEPS`].
pub(crate) struct ConstLines {
    pub(crate) path: EntityPath,
    pub(crate) values: Vec<f64>,
    pub(crate) legends: Vec<String>,
    pub(crate) keys: Vec<String>,
}

/// One recorded quantity: one entity, one series per name.
pub(crate) struct Group {
    pub(crate) path: EntityPath,
    pub(crate) legends: Vec<String>,
    pub(crate) keys: Vec<String>,
    pub(crate) style: Style,
    pub(crate) lower: Option<ConstLines>,
    pub(crate) upper: Option<ConstLines>,
}

impl Group {
    fn len(&self) -> usize {
        self.keys.len()
    }
}

/// Writes one run to a rerun `.rrd` file.
pub struct Recorder {
    path: PathBuf,
    encoder: Option<Encoder<File>>,
    store_id: StoreId,
    options: RecorderOptions,
    kind: RunKind,
    q: Group,
    q_target: Group,
    q_steady: Group,
    q_err: Group,
    qd: Group,
    x: Group,
    u: Group,
    disturbance: Group,
    parameters: Group,
    terminal_boundary: ConstLines,
    fixed: FixedPaths,
    mode_names: Vec<String>,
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
    /// The mode and status words (in that order) last logged as text (text is logged on
    /// a change only).
    last_text: [String; 2],
    /// Whether the last step drew disturbance arrows (the next step without clears them).
    arrows_shown: bool,
}

/// Entity paths that do not depend on names.
pub(crate) struct FixedPaths {
    pub(crate) phi: EntityPath,
    pub(crate) decrease: EntityPath,
    pub(crate) mu_l: EntityPath,
    pub(crate) terminal_level: EntityPath,
    pub(crate) mode_code: EntityPath,
    pub(crate) mode_text: EntityPath,
    pub(crate) status_code: EntityPath,
    pub(crate) status_text: EntityPath,
    pub(crate) solve_time: EntityPath,
    pub(crate) events: EntityPath,
    pub(crate) skeleton: EntityPath,
}

impl FixedPaths {
    fn new() -> Self {
        Self {
            phi: entity_path(&["cost", "phi"]),
            decrease: entity_path(&["cost", "decrease"]),
            mu_l: entity_path(&["cost", "mu_l"]),
            terminal_level: entity_path(&["terminal", "level"]),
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

pub(crate) const BOUND_COLOR: (u8, u8, u8) = (200, 40, 40);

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

/// What a group is built from.
struct GroupSpec<'a> {
    parts: &'a [&'a str],
    names: &'a [String],
    names_field: &'static str,
    /// Per-name text between the name and the unit in the legend (e.g. ` target`).
    label: &'a str,
    units: &'a [String],
    bounds: &'a [Interval],
    bounds_field: &'static str,
    style: Style,
}

fn legend(name: &str, label: &str, unit: &str) -> String {
    if unit.is_empty() {
        format!("{name}{label}")
    } else {
        format!("{name}{label} [{unit}]")
    }
}

fn make_group(path: &Path, g: &GroupSpec<'_>) -> Result<Group, RecordError> {
    check_names(path, g.names_field, g.names)?;
    if !g.bounds.is_empty() && g.bounds.len() != g.names.len() {
        return Err(RecordError::Dimension {
            path: path.to_path_buf(),
            k: 0,
            field: g.bounds_field,
            names: g.names_field,
            got: g.bounds.len(),
            expected: g.names.len(),
        });
    }
    let unit = |i: usize| g.units.get(i).map_or("", String::as_str);
    let limits = |side: &str, pick: fn(&Interval) -> f64| {
        let mut lines = ConstLines {
            path: entity_path(&[g.parts, &[side]].concat()),
            values: Vec::new(),
            legends: Vec::new(),
            keys: Vec::new(),
        };
        for (i, (name, b)) in g.names.iter().zip(g.bounds).enumerate() {
            let v = pick(b);
            if v.is_finite() {
                lines.values.push(v);
                lines
                    .legends
                    .push(legend(name, &format!("{} {side} limit", g.label), unit(i)));
                lines.keys.push(name.clone());
            }
        }
        (!lines.values.is_empty()).then_some(lines)
    };
    Ok(Group {
        path: entity_path(g.parts),
        legends: g
            .names
            .iter()
            .enumerate()
            .map(|(i, n)| legend(n, g.label, unit(i)))
            .collect(),
        keys: g.names.to_vec(),
        style: g.style,
        lower: limits("lower", |b| b.lower),
        upper: limits("upper", |b| b.upper),
    })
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
        let kind = meta.kind();
        let joints = &meta.joint_names;
        if !meta.joint_units.is_empty() && meta.joint_units.len() != joints.len() {
            return Err(RecordError::Dimension {
                path: path.to_path_buf(),
                k: 0,
                field: "joint_units",
                names: "joint_names",
                got: meta.joint_units.len(),
                expected: joints.len(),
            });
        }
        let pos_units: Vec<String> = (0..joints.len())
            .map(|i| {
                meta.joint_units
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| "rad".into())
            })
            .collect();
        let vel_units: Vec<String> = pos_units.iter().map(|u| format!("{u}/s")).collect();
        let effort = |u: &String| if u == "m" { "N" } else { "N m" }.to_string();
        // A robot's inputs and disturbances are joint efforts when they are named by joint.
        let effort_units = |names: &[String]| -> Vec<String> {
            names
                .iter()
                .map(|n| {
                    joints
                        .iter()
                        .position(|j| j == n)
                        .map_or_else(String::new, |i| effort(&pos_units[i]))
                })
                .collect()
        };
        let u_units = effort_units(&meta.input_names);
        let d_units = effort_units(&meta.disturbance_names);
        let joint = |parts: &'static [&'static str],
                     label: &'static str,
                     units: &[String],
                     bounds: &[Interval],
                     bounds_field: &'static str| {
            make_group(
                path,
                &GroupSpec {
                    parts,
                    names: joints,
                    names_field: "joint_names",
                    label,
                    units,
                    bounds,
                    bounds_field,
                    style: Style::Line,
                },
            )
        };
        let q = joint(&["state", "q"], "", &pos_units, &meta.q_bounds, "q_bounds")?;
        let q_target = joint(&["state", "q", "target"], " target", &pos_units, &[], "")?;
        let q_steady = joint(
            &["state", "q", "steady_state"],
            " steady state",
            &pos_units,
            &[],
            "",
        )?;
        let q_err = joint(
            &["state", "q_err"],
            " q - q*",
            &pos_units,
            &meta.q_err_bounds,
            "q_err_bounds",
        )?;
        let qd = joint(
            &["state", "qd"],
            "",
            &vel_units,
            &meta.qd_bounds,
            "qd_bounds",
        )?;
        let x = make_group(
            path,
            &GroupSpec {
                parts: &["state", "x"],
                names: &meta.state_names,
                names_field: "state_names",
                label: "",
                units: &[],
                bounds: &meta.x_bounds,
                bounds_field: "x_bounds",
                // The paper's examples are discrete time: a state exists at the steps only.
                style: if kind == RunKind::Model {
                    Style::Points
                } else {
                    Style::Line
                },
            },
        )?;
        let u = make_group(
            path,
            &GroupSpec {
                parts: &["control", "u"],
                names: &meta.input_names,
                names_field: "input_names",
                label: "",
                units: &u_units,
                bounds: &meta.u_bounds,
                bounds_field: "u_bounds",
                style: Style::Step,
            },
        )?;
        let disturbance = make_group(
            path,
            &GroupSpec {
                parts: &["disturbance"],
                names: &meta.disturbance_names,
                names_field: "disturbance_names",
                label: "",
                units: &d_units,
                bounds: &[],
                bounds_field: "",
                style: Style::Step,
            },
        )?;
        let parameters = make_group(
            path,
            &GroupSpec {
                parts: &["parameters"],
                names: &meta.parameter_names,
                names_field: "parameter_names",
                label: "",
                units: &[],
                bounds: &[],
                bounds_field: "",
                style: Style::Line,
            },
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
        let store_id = StoreId::random(StoreKind::Recording, app_id.clone());
        let mut recorder = Self {
            path: path.to_path_buf(),
            encoder: Some(encoder),
            store_id,
            options: RecorderOptions {
                flush_every_steps: options.flush_every_steps.max(1),
                max_flush_interval: options.max_flush_interval,
            },
            kind,
            q,
            q_target,
            q_steady,
            q_err,
            qd,
            x,
            u,
            disturbance,
            parameters,
            terminal_boundary: ConstLines {
                path: entity_path(&["terminal", "boundary"]),
                values: vec![1.0],
                legends: vec!["terminal set boundary x'Px / alpha = 1".into()],
                keys: Vec::new(),
            },
            fixed: FixedPaths::new(),
            mode_names: meta.mode_names.clone(),
            robot: None,
            pending: BTreeMap::new(),
            steps_logged: 0,
            steps_since_flush: 0,
            last_flush: Instant::now(),
            bounds_drawn_at: 0,
            last_step: None,
            terminal_seen: false,
            last_text: [String::new(), String::new()],
            arrows_shown: false,
        };
        // The blueprint goes first: a viewer that opens the file lays it out before the
        // first data arrives.
        recorder.write_blueprint(meta, app_id)?;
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

    /// The kind of run, as [`RunMeta::kind`] decided it.
    pub fn kind(&self) -> RunKind {
        self.kind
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
        for (field, names, got, expected) in [
            ("q", "joint_names", s.q.len(), self.q.len()),
            ("q_err", "joint_names", s.q_err.len(), self.q_err.len()),
            ("qd", "joint_names", s.qd.len(), self.qd.len()),
            ("target", "joint_names", s.target.len(), self.q.len()),
            (
                "steady_state",
                "joint_names",
                s.steady_state.len(),
                self.q.len(),
            ),
            ("x", "state_names", s.x.len(), self.x.len()),
            ("u", "input_names", s.u.len(), self.u.len()),
            (
                "disturbance",
                "disturbance_names",
                s.disturbance.len(),
                self.disturbance.len(),
            ),
            (
                "parameters",
                "parameter_names",
                s.parameters.len(),
                self.parameters.len(),
            ),
        ] {
            self.check_len(k, field, names, got, expected)?;
        }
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

        let mut rows: Vec<(EntityPath, Scalars)> = Vec::new();
        for (group, values) in [
            (&self.q, s.q),
            (&self.q_target, s.target),
            (&self.q_steady, s.steady_state),
            (&self.q_err, s.q_err),
            (&self.qd, s.qd),
            (&self.x, s.x),
            (&self.u, s.u),
            (&self.disturbance, s.disturbance),
            (&self.parameters, s.parameters),
        ] {
            if values.is_empty() {
                continue;
            }
            rows.push((group.path.clone(), Scalars::new(values.iter().copied())));
        }
        if draw_bounds {
            rows.extend(self.bound_rows(false));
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
                rows.push((p.clone(), Scalars::single(v)));
            }
        }
        if s.terminal_level.is_some() && (draw_bounds || !self.terminal_seen) {
            self.terminal_seen = true;
            let b = &self.terminal_boundary;
            rows.push((b.path.clone(), Scalars::new(b.values.iter().copied())));
        }
        let f = &self.fixed;
        rows.push((f.mode_code.clone(), Scalars::single(s.mode_code as f64)));
        if !s.status.is_empty() {
            rows.push((f.status_code.clone(), Scalars::single(s.status_code as f64)));
        }
        let mode_text = f.mode_text.clone();
        let status_text = f.status_text.clone();
        let skeleton_path = f.skeleton.clone();

        for (p, v) in rows {
            self.push_row(&p, &tp, &v);
        }
        // Text only when the word changes: a per-step line would bury the events.
        let texts = [
            (&mode_text, s.mode, s.mode_level, 0),
            (&status_text, s.status, s.status_level, 1),
        ];
        for (path, word, level, slot) in texts {
            if !word.is_empty() && word != self.last_text[slot] {
                self.push_row(path, &tp, &TextLog::new(word).with_level(level.as_str()));
                self.last_text[slot].clear();
                self.last_text[slot].push_str(word);
            }
        }
        if !s.link_poses.is_empty()
            && let Some(mut robot) = self.robot.take()
        {
            for (path, pose) in robot.link_paths.iter().zip(s.link_poses) {
                self.push_row(path, &tp, &transform(pose));
            }
            let strips = skeleton(&robot, s.link_poses);
            self.push_row(&skeleton_path, &tp, &LineStrips3D::new(strips));
            self.extend_trail(&mut robot, &tp, s.link_poses);
            self.robot = Some(robot);
        }
        if !s.disturbance_arrows.is_empty() || self.arrows_shown {
            let f32s = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
            let a = s.disturbance_arrows;
            let arrows = Arrows3D::from_vectors(a.iter().map(|a| f32s(a.vector)))
                .with_origins(a.iter().map(|a| f32s(a.origin)))
                .with_labels(a.iter().map(|a| a.label.as_str()))
                .with_colors([Color::from_rgb(231, 76, 60)]);
            let path = entity_path(&["robot", "disturbance"]);
            self.push_row(&path, &tp, &arrows);
            self.arrows_shown = !a.is_empty();
        }

        self.steps_logged += 1;
        self.last_step = Some((tp, draw_bounds));
        if flush_due {
            self.flush()?;
        }
        Ok(())
    }

    /// The limit lines' rows (and the terminal boundary's when `with_terminal`).
    fn bound_rows(&self, with_terminal: bool) -> Vec<(EntityPath, Scalars)> {
        let mut rows = Vec::new();
        for g in self.groups() {
            for lines in [&g.lower, &g.upper].into_iter().flatten() {
                rows.push((
                    lines.path.clone(),
                    Scalars::new(lines.values.iter().copied()),
                ));
            }
        }
        if with_terminal && self.terminal_seen {
            let b = &self.terminal_boundary;
            rows.push((b.path.clone(), Scalars::new(b.values.iter().copied())));
        }
        rows
    }

    /// Every scalar group, in the order of the crate documentation's table.
    pub(crate) fn groups(&self) -> [&Group; 9] {
        [
            &self.q,
            &self.q_target,
            &self.q_steady,
            &self.q_err,
            &self.qd,
            &self.x,
            &self.u,
            &self.disturbance,
            &self.parameters,
        ]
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

    /// Logs several archetypes as one static row of one chunk.
    fn log_static_parts(
        &mut self,
        path: &EntityPath,
        parts: &[&dyn AsComponents],
    ) -> Result<(), RecordError> {
        self.ensure_open()?;
        let batches: Vec<_> = parts
            .iter()
            .flat_map(|a| a.as_serialized_batches())
            .collect();
        let chunk = Chunk::builder(path.clone())
            .with_serialized_batches(RowId::new(), TimePoint::default(), batches)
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
        // Extend the bound lines to the last step, close the trail.
        let last = self.last_step.take();
        if let Some((tp, false)) = &last {
            for (p, v) in self.bound_rows(true) {
                self.push_row(&p, tp, &v);
            }
        }
        if let (Some((tp, _)), Some(mut robot)) = (&last, self.robot.take()) {
            self.log_trail_segment(&mut robot, tp);
            self.robot = Some(robot);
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
        assert_eq!(o.flush_every_steps, 200);
        assert_eq!(o.max_flush_interval, Some(Duration::from_secs(2)));
    }
}
