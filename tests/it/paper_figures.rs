//! The paper's six figures (Scokaert, Mayne, Rawlings, Section V, Figs. 1-6:
//! `scenarios/paper/*.toml`) regenerated as PNGs: each scenario is run
//! closed loop in process (`feasible_runner::run_in_process`, the code `sim-loop` runs) to
//! a trace, which the real `feasible plot` binary draws at a declared size into this
//! test's scratch folder. Each PNG is decoded here with the `png` crate (independently of
//! `feasible-plot`'s own reader) and must:
//!
//! * have exactly the declared width and height (the IHDR bytes and the decoded frame);
//! * not be blank: many distinct colours and a sizeable share of non-white pixels;
//! * show the step modes: the colour `feasible_plot::mode_colour` gives each mode that
//!   occurs in the trace is present (the mode strip draws every step in it).

use std::path::Path;
use std::time::Duration;

use crate::common::*;
use feasible_vocab::StepMode;

/// Cap of one `feasible plot` call (wall time, dev profile, loaded machine).
const CAP: Duration = Duration::from_secs(120);
/// The declared figure size (not the default, so that the option is what is checked).
const SIZE: (u32, u32) = (1000, 640);

/// Decoded RGB pixels, from the PNG's own header and data.
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        bytes.get(..8),
        Some(&[0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'][..]),
        "{}: PNG signature",
        path.display()
    );
    assert_eq!(bytes.get(12..16), Some(&b"IHDR"[..]));
    let be =
        |at: usize| u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let (hw, hh) = (be(16), be(20));

    let mut decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!((info.width, info.height), (hw, hh), "IHDR and frame agree");
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("{}: colour type {other:?}", path.display()),
    };
    let pixels: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    assert_eq!(pixels.len(), (hw * hh) as usize);
    (hw, hh, pixels)
}

#[test]
fn the_six_paper_figures_are_images_of_the_declared_size() {
    let dir = scratch("paper-figures");
    let mut scenarios: Vec<_> = tomls_under(&repo().join("scenarios/paper"));
    scenarios.sort();
    assert_eq!(scenarios.len(), 6, "the paper's six runs: {scenarios:?}");
    for path in &scenarios {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let scenario = feasible_scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
        let trace = dir.join(format!("{stem}.jsonl"));
        let opts = feasible_runner::RunOptions {
            trace: Some(trace.clone()),
            ..Default::default()
        };
        let run = feasible_runner::run_in_process(&scenario, &opts)
            .unwrap_or_else(|e| panic!("{stem}: {e}"));
        // Constraints as the files declare them (Example 1: |x| <= 1, |u| <= 0.5;
        // Example 2: |x| <= 2.5, |u| <= 2).
        let (xb, ub) = if stem.starts_with("example1") {
            ("1", "0.5")
        } else {
            ("2.5", "2")
        };
        let fig = dir.join(format!("{stem}.png"));
        let (w, h) = (SIZE.0.to_string(), SIZE.1.to_string());
        let o = run_capped(
            FEASIBLE,
            &[
                "plot",
                &trace.to_string_lossy(),
                "-o",
                &fig.to_string_lossy(),
                "--x-bound",
                xb,
                "--u-bound",
                ub,
                "--title",
                &stem,
                "--width",
                &w,
                "--height",
                &h,
            ],
            &dir,
            CAP,
        );
        assert_eq!(o.code, Some(0), "{stem}: {}", o.describe());

        let (fw, fh, pixels) = decode(&fig);
        assert_eq!((fw, fh), SIZE, "{stem}: declared size");
        let mut colours: Vec<[u8; 3]> = pixels.clone();
        colours.sort_unstable();
        colours.dedup();
        let ink = pixels.iter().filter(|p| **p != [255, 255, 255]).count();
        let share = ink as f64 / pixels.len() as f64;
        // Axes, text, series, shading and the mode strip: far from blank, far from filled.
        assert!(colours.len() >= 32, "{stem}: {} colours", colours.len());
        assert!((0.02..0.9).contains(&share), "{stem}: {share:.3} non-white");
        for mode in StepMode::ALL {
            let steps = run.trace.iter().filter(|r| r.mode == mode).count();
            if steps > 0 {
                let c = feasible_plot::mode_colour(mode);
                let n = pixels.iter().filter(|p| **p == c).count();
                assert!(
                    n > 0,
                    "{stem}: {steps} steps in {} but no pixel of {c:?}",
                    mode.as_str()
                );
            }
        }
    }
}
