//! The warm-start (and local-law) step does not allocate: a counting global allocator
//! counts allocations made by this thread while stepping.
#![allow(unsafe_code, clippy::unwrap_used, missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use feasible_mpc::examples::{example1_problem, example2_problem};
use feasible_mpc::{Controller, Mode, PredictionModel, SuboptimalMpc, SuboptimalOptions};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; only adds a thread-local counter.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|on| on.set(true));
    let r = f();
    COUNTING.with(|on| on.set(false));
    (r, COUNT.with(|c| c.get()))
}

fn run_counted<M: PredictionModel>(
    ctrl: &mut SuboptimalMpc<M>,
    model: &M,
    x0: &[f64],
    steps: usize,
) -> (usize, usize) {
    let n = x0.len();
    let mut x = [0.0f64; 4];
    let mut next = [0.0f64; 4];
    x[..n].copy_from_slice(x0);
    let mut u = [0.0f64; 4];
    // First step: finds the initial plan (allocates inside the solver).
    let r = ctrl.step(&x[..n]).unwrap();
    let m = r.control.len();
    u[..m].copy_from_slice(&r.control);
    model.step(&x[..n], &u[..m], &mut next[..n]);
    x[..n].copy_from_slice(&next[..n]);
    let mut warm = 0;
    let mut allocs = 0;
    for _ in 0..steps {
        let (mode, a) = count(|| {
            let r = ctrl.step(&x[..n]).unwrap();
            u[..m].copy_from_slice(&r.control);
            r.mode
        });
        assert!(
            matches!(mode, Mode::WarmStart | Mode::Local),
            "mode {mode:?}"
        );
        if mode == Mode::WarmStart {
            warm += 1;
        }
        allocs += a;
        model.step(&x[..n], &u[..m], &mut next[..n]);
        x[..n].copy_from_slice(&next[..n]);
    }
    (warm, allocs)
}

#[test]
fn warm_start_steps_do_not_allocate() {
    // The counter itself works: a fresh Vec is one allocation.
    let (v, a) = count(|| vec![1u8; 16]);
    assert_eq!((v.len(), a), (16, 1));
    // Algorithm 1 (classical) on Example 1: every nominal step after the first is a warm start.
    let p = example1_problem(false).unwrap();
    let model = p.model.clone();
    let opts = SuboptimalOptions {
        mu: 1.0,
        ..SuboptimalOptions::default()
    };
    let mut c = SuboptimalMpc::new_linear(p, opts.clone()).unwrap();
    let (warm, allocs) = run_counted(&mut c, &model, &[1.0, 1.0], 200);
    assert_eq!(warm, 200);
    assert_eq!(allocs, 0, "allocations on the warm-start path");

    // Algorithm 2 (dual-mode) on Example 1: warm starts, then the local law.
    let p = example1_problem(true).unwrap();
    let mut c = SuboptimalMpc::new_linear(p, opts).unwrap();
    let (warm, allocs) = run_counted(&mut c, &model, &[1.0, 1.0], 200);
    assert!(warm >= 1);
    assert_eq!(allocs, 0, "allocations on the warm-start/local path");

    // Algorithm 2 with the nonlinear model of Example 2 (nominal, from x0 = 1).
    let p = example2_problem();
    let model2 = p.model;
    let mut c = SuboptimalMpc::new_nonlinear(
        p,
        SuboptimalOptions {
            mu: 0.1,
            ..SuboptimalOptions::default()
        },
    )
    .unwrap();
    let (_, allocs) = run_counted(&mut c, &model2, &[1.0], 100);
    assert_eq!(
        allocs, 0,
        "allocations on the nonlinear warm-start/local path"
    );
}
