//! The static description of a run: recording properties, the run document, legend names
//! and styling of every series.

use re_log_types::EntityPath;
use re_sdk_types::archetypes::{RecordingInfo, SeriesLines, TextDocument};
use re_sdk_types::components::{Color, InterpolationMode, Timestamp};

use super::{BOUND_COLOR, Recorder};
use crate::error::RecordError;
use crate::sample::RunMeta;
use crate::schema::entity_path;

impl Recorder {
    pub(super) fn log_meta(&mut self, meta: &RunMeta) -> Result<(), RecordError> {
        let mut info = RecordingInfo::new().with_start_time(Timestamp::now());
        if !meta.scenario.is_empty() {
            info = info.with_name(meta.scenario.as_str());
        }
        self.log_static(&EntityPath::properties(), &info)?;

        let mut doc = format!("# {}\n\n{}\n\n", meta.scenario, meta.description);
        if let Some(robot) = &meta.robot {
            doc.push_str(&format!("* robot: `{robot}`\n"));
        }
        if let Some(mu) = meta.mu {
            doc.push_str(&format!("* mu: {mu}\n"));
        }
        for (label, names) in [
            ("joints", &meta.joint_names),
            ("states", &meta.state_names),
            ("inputs", &meta.input_names),
            ("disturbances", &meta.disturbance_names),
            ("parameters", &meta.parameter_names),
        ] {
            if !names.is_empty() {
                doc.push_str(&format!("* {label}: {}\n", names.join(", ")));
            }
        }
        self.log_static(&entity_path(&["run"]), &TextDocument::from_markdown(doc))?;

        // Legend names for every series, and styling of the bound lines.
        let groups = [
            (&self.q, &meta.joint_names),
            (&self.qd, &meta.joint_names),
            (&self.x, &meta.state_names),
            (&self.u, &meta.input_names),
            (&self.disturbance, &meta.disturbance_names),
            (&self.parameters, &meta.parameter_names),
        ];
        let mut statics: Vec<(EntityPath, SeriesLines)> = Vec::new();
        for (series, names) in groups {
            for (s, name) in series.iter().zip(names.iter()) {
                statics.push((
                    s.path.clone(),
                    SeriesLines::new().with_names([name.as_str()]),
                ));
                if let Some((lo, _, hi, _)) = &s.bounds {
                    for (p, label) in [(lo, "lower"), (hi, "upper")] {
                        statics.push((
                            p.clone(),
                            SeriesLines::new()
                                .with_names([format!("{name} {label} limit")])
                                .with_colors([Color::from_rgb(
                                    BOUND_COLOR.0,
                                    BOUND_COLOR.1,
                                    BOUND_COLOR.2,
                                )]),
                        ));
                    }
                }
            }
        }
        let f = &self.fixed;
        for (p, name) in [
            (&f.phi, "phi"),
            (&f.decrease, "decrease"),
            (&f.mu_l, "mu L"),
            (&f.terminal_level, "x'Px/alpha"),
            (&f.solve_time, "solve time [us]"),
        ] {
            statics.push((p.clone(), SeriesLines::new().with_names([name])));
        }
        statics.push((
            f.terminal_boundary.clone(),
            SeriesLines::new()
                .with_names(["terminal set boundary"])
                .with_colors([Color::from_rgb(BOUND_COLOR.0, BOUND_COLOR.1, BOUND_COLOR.2)]),
        ));
        for (p, name) in [(&f.mode_code, "mode"), (&f.status_code, "status")] {
            statics.push((
                p.clone(),
                SeriesLines::new()
                    .with_names([name])
                    .with_interpolation_mode(InterpolationMode::StepAfter),
            ));
        }
        for (p, archetype) in &statics {
            self.log_static(p, archetype)?;
        }
        Ok(())
    }
}
