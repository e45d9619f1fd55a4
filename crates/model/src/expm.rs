//! The matrix exponential by scaling and squaring with Padé approximants
//! (Higham, "The scaling and squaring method for the matrix exponential
//! revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3), and the
//! exact zero-order-hold discretization built on it.

use nalgebra::DMatrix;

use crate::error::ModelError;

/// Padé degree thresholds `theta_m` on the 1-norm (Higham 2005, Table 2.3).
#[allow(clippy::excessive_precision)] // digits as printed in the paper
const THETA: [(usize, f64); 5] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_230e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068e0),
    (13, 5.371_920_351_148_152e0),
];

const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const B7: [f64; 8] = [
    17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
];
const B9: [f64; 10] = [
    17643225600.0,
    8821612800.0,
    2075673600.0,
    302702400.0,
    30270240.0,
    2162160.0,
    110880.0,
    3960.0,
    90.0,
    1.0,
];
const B13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `exp(a)` for a square matrix.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, ModelError> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(ModelError::Dimension {
            what: "expm (square matrix)",
            expected: n,
            got: a.ncols(),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::Numerical {
            what: "expm",
            fault: "the matrix has a NaN or infinite entry".into(),
        });
    }
    let ident = DMatrix::<f64>::identity(n, n);
    let norm = norm1(a);
    let a2 = a * a;
    for &(m, theta) in THETA.iter().take(4) {
        if norm <= theta {
            let (u, v) = match m {
                3 => odd_even(a, &a2, &B3, &ident),
                5 => odd_even(a, &a2, &B5, &ident),
                7 => odd_even(a, &a2, &B7, &ident),
                _ => odd_even(a, &a2, &B9, &ident),
            };
            return pade_solve(&u, &v);
        }
    }
    // Degree 13 with scaling.
    let theta13 = THETA[4].1;
    let s = if norm > theta13 {
        (norm / theta13).log2().ceil().max(0.0)
    } else {
        0.0
    };
    if s > 1000.0 {
        return Err(ModelError::Numerical {
            what: "expm",
            fault: format!("norm {norm} too large to scale"),
        });
    }
    let s = s as i32;
    let scale = 2f64.powi(-s);
    let a1 = a * scale;
    let a2 = &a1 * &a1;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = &B13;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &ident * b[1];
    let u = &a1 * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &ident * b[0];
    let mut r = pade_solve(&u, &v)?;
    for _ in 0..s {
        r = &r * &r;
    }
    Ok(r)
}

/// `U = A sum_{k odd} b_k A^{k-1}`, `V = sum_{k even} b_k A^k` for low degrees.
fn odd_even(
    a: &DMatrix<f64>,
    a2: &DMatrix<f64>,
    b: &[f64],
    ident: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut pow = ident.clone(); // A^(2k)
    let mut u_inner = DMatrix::zeros(a.nrows(), a.ncols());
    let mut v = DMatrix::zeros(a.nrows(), a.ncols());
    for pair in b.chunks(2) {
        if let Some(&even) = pair.first() {
            v += &pow * even;
        }
        if let Some(&odd) = pair.get(1) {
            u_inner += &pow * odd;
        }
        pow = &pow * a2;
    }
    (a * u_inner, v)
}

/// `(V - U)^-1 (V + U)`.
fn pade_solve(u: &DMatrix<f64>, v: &DMatrix<f64>) -> Result<DMatrix<f64>, ModelError> {
    let p = v + u;
    let q = v - u;
    q.lu().solve(&p).ok_or_else(|| ModelError::Numerical {
        what: "expm",
        fault: "singular Padé denominator".into(),
    })
}

/// Exact zero-order-hold discretization of `xdot = A_c x + B_c u` over `dt`:
/// `A = exp(A_c dt)`, `B = int_0^dt exp(A_c s) ds B_c`, both read off
/// `exp([[A_c, B_c], [0, 0]] dt)` (Van Loan 1978).
pub fn zoh(
    ac: &DMatrix<f64>,
    bc: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
    let n = ac.nrows();
    let m = bc.ncols();
    if ac.ncols() != n {
        return Err(ModelError::Dimension {
            what: "zoh A_c columns",
            expected: n,
            got: ac.ncols(),
        });
    }
    if bc.nrows() != n {
        return Err(ModelError::Dimension {
            what: "zoh B_c rows",
            expected: n,
            got: bc.nrows(),
        });
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ModelError::InvalidParameter {
            field: "dt".into(),
            value: dt,
            fault: "must be finite and > 0",
        });
    }
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(ac * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(bc * dt));
    let e = expm(&aug)?;
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).norm() / b.norm().max(1e-300)
    }

    #[test]
    fn rotation_generator_gives_rotation() {
        // exp([[0, -t], [t, 0]]) = [[cos t, -sin t], [sin t, cos t]] for any t,
        // exercising all Padé degrees and the scaling.
        for t in [1e-3, 0.1, 0.5, 1.5, 4.0, 30.0, 300.0] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, -t, t, 0.0]);
            let e = expm(&a).expect("expm");
            let (s, c) = f64::sin_cos(t);
            let expected = DMatrix::from_row_slice(2, 2, &[c, -s, s, c]);
            assert!(rel_err(&e, &expected) < 1e-12 * t.max(1.0), "t = {t}");
        }
    }

    #[test]
    fn moler_van_loan_example() {
        // A = [[-49, 24], [-64, 31]] = V diag(-1, -17) V^-1 with V = [[1, 3], [2, 4]]
        // (Moler & Van Loan, "Nineteen dubious ways", example 1).
        let a = DMatrix::from_row_slice(2, 2, &[-49.0, 24.0, -64.0, 31.0]);
        let v = DMatrix::from_row_slice(2, 2, &[1.0, 3.0, 2.0, 4.0]);
        let vinv = DMatrix::from_row_slice(2, 2, &[-2.0, 1.5, 1.0, -0.5]);
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            (-1f64).exp(),
            (-17f64).exp(),
        ]));
        let expected = &v * d * vinv;
        assert!(rel_err(&expm(&a).expect("expm"), &expected) < 1e-12);
    }

    #[test]
    fn nilpotent_is_finite_series() {
        // N strictly upper triangular, N^3 = 0: exp(N) = I + N + N^2/2.
        let nmat = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, -1.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0]);
        let expected = DMatrix::identity(3, 3) + &nmat + &nmat * &nmat * 0.5;
        assert!(rel_err(&expm(&nmat).expect("expm"), &expected) < 1e-14);
    }

    #[test]
    fn zoh_of_double_integrator() {
        // xdot = [[0,1],[0,0]] x + [0,1]' u: A = [[1,h],[0,1]], B = [h^2/2, h]'.
        let ac = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let bc = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let h = 0.05;
        let (a, b) = zoh(&ac, &bc, h).expect("zoh");
        assert!((a[(0, 1)] - h).abs() < 1e-15 && (a[(0, 0)] - 1.0).abs() < 1e-15);
        assert!((b[(0, 0)] - h * h / 2.0).abs() < 1e-16 && (b[(1, 0)] - h).abs() < 1e-15);
    }

    #[test]
    fn rejects_nan() {
        let a = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(matches!(expm(&a), Err(ModelError::Numerical { .. })));
    }
}
