//! Example 1 of the paper (Fig. 4) run closed loop with `feasible-mpc`'s Algorithm 2
//! controller on the exact linear plant, written as a trace and drawn.
//!
//! `cargo run -p feasible-plot --example paper_example1 -- FIG.png [TRACE.jsonl]`
//!
//! Settings as in `scenarios/paper/example1-dual-suboptimal.toml`: `A = [[2, -0.96], [1, 0]]`,
//! `B = [1, 0]'`, `N = 5`, `|u| <= 0.5`, `||x||_inf <= 1`, `W = {||x||_inf <= 0.225}`,
//! `h_L = -Kx` (LQR), `mu = 0.1`, `x_0 = [1, 1]`, 20 steps of 1 s. Used to draw the README
//! figure when the `sim-loop` binary is not at hand; `sim-loop --trace` writes the same
//! format.

use std::path::PathBuf;

use feasible_mpc::{Controller, SuboptimalMpc, SuboptimalOptions, examples};
use feasible_plot::{Bound, PlotMeta, plot_trace};
use feasible_vocab::{TraceRecord, write_trace};

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let png = PathBuf::from(
        args.next()
            .unwrap_or_else(|| "example1-dual-suboptimal.png".into()),
    );
    let trace_path = args.next().map(PathBuf::from);

    let problem = examples::example1_problem(true)?;
    let opts = SuboptimalOptions {
        mu: 0.1,
        ..SuboptimalOptions::default()
    };
    let mut ctrl = SuboptimalMpc::new_linear(problem, opts)?;
    let mut x = [1.0f64, 1.0];
    let mut trace = Vec::new();
    for k in 0..20u64 {
        let r = ctrl.step(&x)?;
        let u = r.control.first().copied().unwrap_or(0.0);
        let mut rec = TraceRecord::new(k, k as f64, x.to_vec(), vec![u], r.mode);
        rec.phi = finite(r.phi);
        rec.decrease = finite(r.decrease);
        rec.mu_l = finite(r.mu_l);
        // Level of the current state in the box W: ||x||_inf / 0.225.
        rec.terminal_level = Some(x.iter().fold(0.0f64, |a, v| a.max(v.abs())) / 0.225);
        rec.plan_u = r.plan.iter().map(|v| vec![*v]).collect();
        rec.plan_x = r.predicted.chunks(2).map(<[f64]>::to_vec).collect();
        trace.push(rec);
        // The plant: x+ = A x + B u.
        x = [2.0 * x[0] - 0.96 * x[1] + u, x[0]];
    }
    if let Some(p) = &trace_path {
        write_trace(&trace, p)?;
    }
    let meta = PlotMeta {
        title: Some("Example 1 (Fig. 4): suboptimal dual-mode MPC, N = 5, µ = 0.1".into()),
        x_bounds: vec![Bound::symmetric(1.0)],
        u_bounds: vec![Bound::symmetric(0.5)],
        terminal_set_label: Some("W = {‖x‖∞ ≤ 0.225}".into()),
        ..PlotMeta::default()
    };
    plot_trace(&trace, &meta, &png, (1000, 700))?;
    let modes: Vec<&str> = trace.iter().map(|r| r.mode.as_str()).collect();
    println!("wrote {}: modes {}", png.display(), modes.join(" "));
    Ok(())
}
