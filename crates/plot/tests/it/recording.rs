//! Figures from rerun recordings (feature `rrd`): a recording written with
//! `feasible-record` from Example 1 under its LQR law (numbers as in `figures.rs`) reads
//! back as the same steps, names and bounds, and draws.
#![cfg(feature = "rrd")]

use std::path::Path;

use feasible_plot::{Bound, mode_colour, render_trace, trace_from_recording};
use feasible_record::{Interval, Recorder, RunMeta, StepSample};
use feasible_vocab::StepMode;

#[test]
fn recording_reads_back_as_a_trace_and_draws() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("feasible-plot-rrd");
    std::fs::create_dir_all(&dir).expect("tmp");
    let path = dir.join("example1-lqr.rrd");
    let meta = RunMeta {
        scenario: "example1-lqr".into(),
        state_names: vec!["x1".into(), "x2".into()],
        input_names: vec!["u".into()],
        x_bounds: vec![Interval::symmetric(1.0); 2],
        u_bounds: vec![Interval::symmetric(0.5)],
        ..RunMeta::default()
    };
    let mut rec = Recorder::create(&path, &meta).expect("create recording");
    let k_gain = [1.4216, -0.795];
    let mut x = [1.0f64, 1.0];
    let mut modes = Vec::new();
    for k in 0..12u64 {
        let u = -(k_gain[0] * x[0] + k_gain[1] * x[1]);
        let inside = x.iter().all(|v| v.abs() <= 0.225);
        let mode = if inside {
            StepMode::Local
        } else if k == 0 {
            StepMode::Restarted
        } else {
            StepMode::WarmStart
        };
        modes.push(mode);
        rec.log_step(&StepSample {
            k,
            t: k as f64,
            x: &x,
            u: &[u],
            mode: mode.as_str(),
            mode_code: mode.index() as i64,
            ..StepSample::default()
        })
        .expect("log step");
        x = [2.0 * x[0] - 0.96 * x[1] + u, x[0]];
    }
    rec.finish().expect("finish");

    let (trace, meta) = trace_from_recording(&path).expect("read recording");
    assert_eq!(trace.len(), 12);
    assert_eq!(trace.iter().map(|r| r.mode).collect::<Vec<_>>(), modes);
    // x_1 = [0.4134, 1] by hand (see figures.rs).
    assert!((trace[1].x[0] - 0.4134).abs() < 1e-4 && (trace[1].x[1] - 1.0).abs() < 1e-12);
    assert_eq!(meta.state_names, vec!["x1", "x2"]);
    assert_eq!(meta.input_names, vec!["u"]);
    assert_eq!(meta.x_bounds, vec![Bound::symmetric(1.0); 2]);
    assert_eq!(meta.u_bounds, vec![Bound::symmetric(0.5)]);
    assert_eq!(meta.title.as_deref(), Some("example1-lqr"));

    let fig = render_trace(&trace, &meta, (800, 560)).expect("render");
    let swatch = fig.count_colour(mode_colour(StepMode::Failed));
    assert!(fig.count_colour(mode_colour(StepMode::Local)) > swatch);
    std::fs::remove_dir_all(&dir).ok();
}
