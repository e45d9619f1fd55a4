//! The Riccati Newton step equals a dense solve of the assembled KKT system.

use feasible_ocp::riccati::Riccati;
use nalgebra::{DMatrix, DVector};

use crate::common::Rng;

/// Builds the step problem's KKT matrix densely (decision `(du_0..du_{N-1}, dx_1..dx_N)`,
/// then the dynamics multipliers), solves it by LU with partial pivoting, and compares
/// with the recursion. The barrier weights `10^[-8, 8]` on the diagonals are what make
/// interior-point Newton systems ill-conditioned.
fn compare(rng: &mut Rng, n: usize, m: usize, nn: usize) -> f64 {
    let a = rng.matrix(n, n) * (1.0 / (n as f64).sqrt());
    let b = rng.matrix(n, m);
    let mut hx = vec![DMatrix::zeros(n, n)];
    let mut hu = Vec::new();
    for _ in 0..nn {
        let mut h = rng.spd(m, 0.0);
        for i in 0..m {
            h[(i, i)] += 10f64.powf(rng.range(-8.0, 8.0));
        }
        hu.push(h);
        // State blocks only positive semidefinite plus barrier weights.
        let mut h = rng.spd(n, 0.0);
        for i in 0..n {
            h[(i, i)] += 10f64.powf(rng.range(-8.0, 8.0));
        }
        hx.push(h);
    }
    let gx: Vec<f64> = (0..(nn + 1) * n)
        .map(|i| if i < n { 0.0 } else { rng.normal() })
        .collect();
    let gu: Vec<f64> = (0..nn * m).map(|_| rng.normal()).collect();
    let c: Vec<f64> = (0..nn * n).map(|_| rng.normal()).collect();
    let mut ric = Riccati::new(&a, &b, nn);
    ric.factor(&hx, &hu).unwrap();
    let mut dx = vec![0.0; (nn + 1) * n];
    let mut du = vec![0.0; nn * m];
    let mut dy = vec![0.0; nn * n];
    ric.solve([&gx, &gu, &c], [&mut dx, &mut du, &mut dy]);
    // One refinement pass: without it the worst case here is ~4e-10 (weights 1e-8 and
    // 1e8 in one block), with it below 1e-12.
    ric.refine([&hx, &hu], [&gx, &gu, &c], [&mut dx, &mut du, &mut dy]);

    let nz = nn * (n + m);
    let dim = nz + nn * n;
    let ui = |k: usize| k * m;
    let xi = |k: usize| nn * m + (k - 1) * n;
    let mut kkt = DMatrix::zeros(dim, dim);
    let mut rhs = DVector::zeros(dim);
    for k in 0..nn {
        kkt.view_mut((ui(k), ui(k)), (m, m)).copy_from(&hu[k]);
        for j in 0..m {
            rhs[ui(k) + j] = -gu[k * m + j];
        }
    }
    for k in 1..=nn {
        kkt.view_mut((xi(k), xi(k)), (n, n)).copy_from(&hx[k]);
        for j in 0..n {
            rhs[xi(k) + j] = -gx[k * n + j];
        }
    }
    // Rows of dx_{k+1} - A dx_k - B du_k = c_k and their transposes.
    for k in 0..nn {
        let r = nz + k * n;
        for i in 0..n {
            kkt[(r + i, xi(k + 1) + i)] = 1.0;
            kkt[(xi(k + 1) + i, r + i)] = 1.0;
            for j in 0..m {
                kkt[(r + i, ui(k) + j)] = -b[(i, j)];
                kkt[(ui(k) + j, r + i)] = -b[(i, j)];
            }
            if k > 0 {
                for j in 0..n {
                    kkt[(r + i, xi(k) + j)] = -a[(i, j)];
                    kkt[(xi(k) + j, r + i)] = -a[(i, j)];
                }
            }
            rhs[r + i] = c[k * n + i];
        }
    }
    // LU with three passes of iterative refinement: the reference's residual is then at
    // the 1e-24 level relative to |K| |z|, far below the tolerance compared against.
    let lu = kkt.clone().lu();
    let mut sol = lu.solve(&rhs).unwrap();
    for _ in 0..3 {
        let r = &rhs - &kkt * &sol;
        sol += lu.solve(&r).unwrap();
    }
    let mut ours = DVector::zeros(dim);
    for k in 0..nn {
        for j in 0..m {
            ours[ui(k) + j] = du[k * m + j];
        }
    }
    for k in 1..=nn {
        for j in 0..n {
            ours[xi(k) + j] = dx[k * n + j];
        }
    }
    for k in 0..nn {
        for j in 0..n {
            ours[nz + k * n + j] = dy[k * n + j];
        }
    }
    (&ours - &sol).amax() / sol.amax().max(1.0)
}

#[test]
fn riccati_step_matches_dense_kkt_solve_over_barrier_weights_1e_minus8_to_1e8() {
    let mut rng = Rng::new(0x5eed_0001);
    let mut worst = 0.0f64;
    for case in 0..300 {
        let (n, m, nn) = if case % 50 == 0 {
            (14, 7, 20)
        } else {
            (rng.int(1, 6), rng.int(1, 4), rng.int(1, 10))
        };
        let err = compare(&mut rng, n, m, nn);
        worst = worst.max(err);
        assert!(
            err < 1e-10,
            "case {case} (n {n}, m {m}, N {nn}): relative difference {err:e}"
        );
    }
    assert!(worst.is_finite());
}
