//! Runtime choice of the instruction set for the Riccati recursion and the residuals.
//!
//! The default target is x86-64 baseline (SSE2, two doubles per instruction). On a CPU
//! with AVX2 the same recursion, compiled for AVX2 (four doubles per instruction), is
//! chosen at run time: the kernels are `#[inline(always)]`, so each variant below is the
//! whole recursion compiled for its instruction set. FMA is deliberately not enabled:
//! without contraction both variants round every product and sum the same way, so they
//! return bit-identical results (tested below) and a solve does not depend on the machine.
//!
//! Calling a `#[target_feature]` function is `unsafe` (it is undefined behaviour on a CPU
//! without the feature); this module is the only place in the crate that does it.
#![allow(unsafe_code)]

use nalgebra::DMatrix;

use crate::riccati::Riccati;
use crate::solver::Solver;

/// Whether the AVX2 variants can run here (the detection result is cached by std).
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

pub(crate) fn factor(
    ric: &mut Riccati,
    hx: &[DMatrix<f64>],
    hu: &[DMatrix<f64>],
) -> Result<(), usize> {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { avx2::factor(ric, hx, hu) };
    }
    ric.factor_kernel(hx, hu)
}

pub(crate) fn solve(ric: &mut Riccati, rhs: [&[f64]; 3], out: [&mut [f64]; 3]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        unsafe { avx2::solve(ric, rhs, out) };
        return;
    }
    ric.solve_kernel(rhs, out);
}

pub(crate) fn refine(
    ric: &mut Riccati,
    h: [&[DMatrix<f64>]; 2],
    rhs: [&[f64]; 3],
    out: [&mut [f64]; 3],
) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        unsafe { avx2::refine(ric, h, rhs, out) };
        return;
    }
    ric.refine_kernel(h, rhs, out);
}

pub(crate) fn residuals(solver: &mut Solver) -> (f64, f64, f64, f64) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { avx2::residuals(solver) };
    }
    solver.residuals_kernel()
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub fn factor(
        ric: &mut Riccati,
        hx: &[DMatrix<f64>],
        hu: &[DMatrix<f64>],
    ) -> Result<(), usize> {
        ric.factor_kernel(hx, hu)
    }

    #[target_feature(enable = "avx2")]
    pub fn solve(ric: &mut Riccati, rhs: [&[f64]; 3], out: [&mut [f64]; 3]) {
        ric.solve_kernel(rhs, out);
    }

    #[target_feature(enable = "avx2")]
    pub fn residuals(solver: &mut Solver) -> (f64, f64, f64, f64) {
        solver.residuals_kernel()
    }

    #[target_feature(enable = "avx2")]
    pub fn refine(
        ric: &mut Riccati,
        h: [&[DMatrix<f64>]; 2],
        rhs: [&[f64]; 3],
        out: [&mut [f64]; 3],
    ) {
        ric.refine_kernel(h, rhs, out);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A deterministic, well-conditioned test matrix.
    fn spd(n: usize, seed: f64) -> DMatrix<f64> {
        let g = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 13) as f64 * seed).sin());
        &g * g.transpose() / n as f64 + DMatrix::identity(n, n)
    }

    #[test]
    fn dispatched_and_portable_recursions_agree_bit_for_bit() {
        let (n, m, nn) = (14, 7, 6);
        let a = DMatrix::from_fn(n, n, |i, j| {
            0.9 * f64::from(u8::from(i == j)) + 0.03 * ((i + 2 * j) as f64).cos()
        });
        let b = DMatrix::from_fn(n, m, |i, j| ((i * 3 + j) as f64).sin());
        let hx: Vec<_> = (0..=nn).map(|k| spd(n, 0.3 + k as f64)).collect();
        let hu: Vec<_> = (0..nn).map(|k| spd(m, 1.7 + k as f64)).collect();
        let gx: Vec<f64> = (0..(nn + 1) * n).map(|i| (i as f64 * 0.37).sin()).collect();
        let gu: Vec<f64> = (0..nn * m).map(|i| (i as f64 * 0.91).cos()).collect();
        let c: Vec<f64> = (0..nn * n).map(|i| (i as f64 * 0.13).sin()).collect();
        let run = |dispatched: bool| {
            let mut ric = Riccati::new(&a, &b, nn);
            let (mut dx, mut du, mut dy) = (
                vec![0.0; (nn + 1) * n],
                vec![0.0; nn * m],
                vec![0.0; nn * n],
            );
            // The kernels called directly are the baseline build (SSE2), callable on
            // any CPU.
            if dispatched {
                factor(&mut ric, &hx, &hu).unwrap();
                solve(&mut ric, [&gx, &gu, &c], [&mut dx, &mut du, &mut dy]);
                refine(
                    &mut ric,
                    [&hx, &hu],
                    [&gx, &gu, &c],
                    [&mut dx, &mut du, &mut dy],
                );
            } else {
                ric.factor_kernel(&hx, &hu).unwrap();
                ric.solve_kernel([&gx, &gu, &c], [&mut dx, &mut du, &mut dy]);
                ric.refine_kernel([&hx, &hu], [&gx, &gu, &c], [&mut dx, &mut du, &mut dy]);
            }
            (dx, du, dy)
        };
        let (fast, base) = (run(true), run(false));
        assert_eq!(fast, base);
        assert!(fast.1.iter().any(|v| *v != 0.0));
    }
}
