//! Figures drawn from traces whose numbers come from theory: Example 1 of the paper under
//! its LQR law, `x_{k+1} = (A - BK) x_k`, `u_k = -K x_k`, with
//! `A = [[2, -0.96], [1, 0]]`, `B = [1, 0]'`, `K = [1.4216, -0.795]`, `x_0 = [1, 1]`.
//!
//! By hand: `A - BK = [[0.5784, -0.165], [1, 0]]`, so `x_1 = [0.4134, 1]`,
//! `x_2 = [0.0741, 0.4134]`, `x_3 = [-0.0254, 0.0741]`: the state enters the paper's
//! `W = {||x||_inf <= 0.225}` at `k = 3` (the paper: "x_3 in W").

use std::path::{Path, PathBuf};

use feasible_plot::{
    Bound, PlotError, PlotMeta, PlotOptions, TerminalMarks, mode_colour, plot_campaign, plot_trace,
    plot_trace_file, png_size, read_png, render_trace, terminal_entry,
};
use feasible_vocab::{Campaign, CampaignCounts, CampaignRun, StepMode, TraceRecord, write_trace};

const K: [f64; 2] = [1.4216, -0.795];
const W_HALF_WIDTH: f64 = 0.225;

/// The closed loop under `u = -Kx` for `steps` steps; the mode is what Algorithm 2 would
/// report in the nominal case: `restarted` at time 0 (no previous plan), `warm-start`
/// outside `W`, `local` inside.
fn example1_lqr_trace(steps: usize) -> Vec<TraceRecord> {
    let mut x = [1.0f64, 1.0];
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let u = -(K[0] * x[0] + K[1] * x[1]);
        let inside = x.iter().all(|v| v.abs() <= W_HALF_WIDTH);
        let mode = match (k, inside) {
            (_, true) => StepMode::Local,
            (0, false) => StepMode::Restarted,
            _ => StepMode::WarmStart,
        };
        out.push(TraceRecord::new(
            k as u64,
            k as f64,
            x.to_vec(),
            vec![u],
            mode,
        ));
        // x+ = A x + B u with A = [[2, -0.96], [1, 0]], B = [1, 0]'.
        x = [2.0 * x[0] - 0.96 * x[1] + u, x[0]];
    }
    out
}

fn example1_meta() -> PlotMeta {
    PlotMeta {
        title: Some("Example 1 under the LQR law u = -Kx".into()),
        x_bounds: vec![Bound::symmetric(1.0)],
        u_bounds: vec![Bound::symmetric(0.5)],
        terminal_set_label: Some("W".into()),
        ..PlotMeta::default()
    }
}

fn out_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("feasible-plot");
    std::fs::create_dir_all(&d).expect("create the test output folder");
    d
}

#[test]
fn example1_state_enters_w_at_step_3() {
    let trace = example1_lqr_trace(20);
    // Hand values above (4 decimals).
    let x3 = &trace[3].x;
    assert!((x3[0] - -0.025_35).abs() < 1e-4 && (x3[1] - 0.0741).abs() < 1e-4);
    assert_eq!(terminal_entry(&trace, TerminalMarks::Mode), Some(3));
}

#[test]
fn trace_figure_has_the_size_content_and_mode_colours() {
    let trace = example1_lqr_trace(20);
    let size = (900, 640);
    let fig = render_trace(&trace, &example1_meta(), size).expect("render");
    assert_eq!((fig.width, fig.height), size);
    assert_eq!(fig.rgb.len(), 900 * 640 * 3);
    // A drawn figure, not a blank one: axes, grid, text, lines, strip.
    let ink = fig.fraction_not([255, 255, 255]);
    assert!(ink > 0.05 && ink < 0.6, "non-white fraction {ink}");

    // Every mode has a legend swatch of the same size; the modes that occur also have
    // strip cells, in proportion to their counts (restarted 1, warm-start 2, local 17).
    let px = |m| fig.count_colour(mode_colour(m));
    let swatch = px(StepMode::Failed);
    assert!(swatch > 0, "legend swatch for `failed`");
    assert_eq!(px(StepMode::Recomputed), swatch, "no recomputed steps");
    assert!(px(StepMode::Restarted) > swatch);
    assert!(px(StepMode::WarmStart) > px(StepMode::Restarted));
    assert!(px(StepMode::Local) > px(StepMode::WarmStart));
    let cell = px(StepMode::Restarted) - swatch;
    let local_cells = (px(StepMode::Local) - swatch) as f64 / cell as f64;
    assert!(
        (local_cells - 17.0).abs() < 1.5,
        "17 local cells, measured {local_cells}"
    );
    // The time inside W is shaded.
    assert!(fig.count_colour([222, 242, 235]) > 1000);
}

#[test]
fn trace_file_round_trip_writes_a_png_of_the_requested_size() {
    let dir = out_dir();
    let trace_path = dir.join("example1-lqr.jsonl");
    let png_path = dir.join("example1-lqr.png");
    let trace = example1_lqr_trace(20);
    write_trace(&trace, &trace_path).expect("write trace");
    let opts = PlotOptions {
        meta: example1_meta(),
        size: (1000, 700),
    };
    let steps = plot_trace_file(&trace_path, &png_path, &opts).expect("plot");
    assert_eq!(steps, 20);
    assert_eq!(png_size(&png_path).expect("IHDR"), (1000, 700));
    // The PNG decodes to exactly the buffer that was rendered (drawing is deterministic).
    let decoded = read_png(&png_path).expect("decode");
    let rendered = render_trace(&trace, &opts.meta, opts.size).expect("render");
    assert_eq!(decoded, rendered);
}

#[test]
fn bad_inputs_name_the_file_and_the_fault() {
    let dir = out_dir();
    let missing = dir.join("no-such-trace.jsonl");
    let e = plot_trace_file(&missing, &dir.join("x.png"), &PlotOptions::default())
        .expect_err("missing file");
    assert!(matches!(e, PlotError::Read { .. }));
    assert!(
        e.to_string().contains("no-such-trace.jsonl: cannot read"),
        "{e}"
    );

    let bad = dir.join("bad.jsonl");
    std::fs::write(
        &bad,
        "{\"k\":0,\"t\":0,\"x\":[1],\"u\":[0],\"mode\":\"local\"}\n{\"k\":1,\"t\":1,\"x\":[1],\"u\":[0],\"mode\":\"local\",\n",
    )
    .expect("write");
    let e =
        plot_trace_file(&bad, &dir.join("x.png"), &PlotOptions::default()).expect_err("cut line");
    assert!(
        e.to_string().contains("bad.jsonl:2: EOF while parsing"),
        "{e}"
    );

    let dims = dir.join("dims.jsonl");
    std::fs::write(
        &dims,
        "{\"k\":0,\"t\":0,\"x\":[1,2],\"u\":[0],\"mode\":\"local\"}\n{\"k\":1,\"t\":1,\"x\":[1],\"u\":[0],\"mode\":\"local\"}\n",
    )
    .expect("write");
    let e = plot_trace_file(&dims, &dir.join("x.png"), &PlotOptions::default())
        .expect_err("dimension change");
    assert!(
        e.to_string()
            .ends_with("dims.jsonl: step 1 (k = 1): x has 1 entries, step 0 has 2"),
        "{e}"
    );

    let trace = example1_lqr_trace(5);
    let unwritable = dir.join("no-such-dir").join("fig.png");
    let e = plot_trace(&trace, &PlotMeta::default(), &unwritable, (800, 600))
        .expect_err("unwritable output");
    assert!(matches!(e, PlotError::Write { .. }));
    assert!(e.to_string().contains("fig.png: cannot write"), "{e}");

    let meta = PlotMeta {
        x_bounds: vec![Bound::symmetric(1.0); 3],
        ..PlotMeta::default()
    };
    let e = render_trace(&trace, &meta, (800, 600)).expect_err("3 bounds for 2 states");
    assert_eq!(
        e.to_string(),
        "meta: x_bounds: has 3 entries; the trace needs 0, 1 or 2"
    );
    let e = render_trace(&trace, &PlotMeta::default(), (10, 10)).expect_err("tiny");
    assert!(
        e.to_string().starts_with("figure size: 10x10 pixels"),
        "{e}"
    );
}

#[test]
fn nan_states_and_long_runs_still_draw() {
    // A refused NaN state (fault tests) reads as `null` in the trace and breaks the line.
    let mut trace = example1_lqr_trace(400);
    trace[7].x[0] = f64::NAN;
    trace[250].mode = StepMode::Failed;
    let fig = render_trace(&trace, &PlotMeta::default(), (800, 500)).expect("render");
    let swatch = fig.count_colour(mode_colour(StepMode::Recomputed));
    assert!(fig.count_colour(mode_colour(StepMode::Failed)) > swatch);
}

#[test]
fn campaign_figure_has_the_size_and_content() {
    // Pass fraction falls from 1 to 0 over the sweep: runs pass while value <= 2.
    let runs: Vec<CampaignRun> = (0..5)
        .flat_map(|i| {
            (0..4u64).map(move |seed| {
                let value = f64::from(i);
                let passed = value <= 2.0 || (value == 3.0 && seed < 2);
                CampaignRun {
                    value,
                    seed: Some(seed),
                    passed,
                    entered_w_s: passed.then_some(1.0),
                    max_violation: Some(0.0),
                    counts: CampaignCounts {
                        failed: u64::from(!passed),
                        ..CampaignCounts::default()
                    },
                    failures: Vec::new(),
                    ..CampaignRun::default()
                }
            })
        })
        .collect();
    let campaign = Campaign {
        scenario: "synthetic".into(),
        parameter: Some("disturbance bound".into()),
        unit: Some("N".into()),
        runs,
        partial: false,
    };
    let path = out_dir().join("campaign.png");
    plot_campaign(&campaign, &path, (800, 500)).expect("plot");
    let fig = read_png(&path).expect("decode");
    assert_eq!((fig.width, fig.height), (800, 500));
    assert!(fig.fraction_not([255, 255, 255]) > 0.03);
    // The pass-fraction line colour (Okabe-Ito blue).
    assert!(fig.count_colour([0, 114, 178]) > 200);
    assert_eq!(
        feasible_plot::holds_up_to(&feasible_plot::campaign_curve(&campaign)),
        Some(2.0)
    );
    // The runs report violations, so the panel of the largest violation per value is drawn
    // (its line colour); without entry times or violations it is not.
    const VIOLATION_LINE: [u8; 3] = [117, 112, 179];
    assert!(fig.count_colour(VIOLATION_LINE) > 50);
    let mut bare = campaign.clone();
    for r in &mut bare.runs {
        r.entered_w_s = None;
        r.max_violation = None;
    }
    let bare_fig = feasible_plot::render_campaign(&bare, (800, 500)).expect("render");
    assert_eq!(bare_fig.count_colour(VIOLATION_LINE), 0);
}
