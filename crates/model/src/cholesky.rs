//! In-place Cholesky factorisation `M = L L'` of a small dense SPD matrix, and
//! the solve `M x = b`, without allocating (nalgebra's `Cholesky` takes the
//! matrix by value, which would force a clone per control step). Public for the
//! plants, which factor mass matrices on their own per-step paths.

use nalgebra::DMatrix;

use crate::error::ModelError;

/// Overwrites the lower triangle of `m` with `L` (`M = L L'`); the strict upper
/// triangle is left untouched. Fails if a pivot is not positive (or not finite).
pub fn factor_in_place(m: &mut DMatrix<f64>, what: &'static str) -> Result<(), ModelError> {
    let n = m.nrows().min(m.ncols());
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return Err(ModelError::NotPositiveDefinite {
                what,
                pivot: j,
                value: d,
            });
        }
        let l = d.sqrt();
        m[(j, j)] = l;
        for i in (j + 1)..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / l;
        }
    }
    Ok(())
}

/// Solves `L L' x = b` in place (`b` becomes `x`), `L` from [`factor_in_place`]. Only
/// the leading `n` entries of `b` take part, `n` the smallest of `l`'s two sizes and
/// `b.len()` (never an index out of range; callers pass a square `l` as long as `b`).
pub fn solve_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows().min(l.ncols()).min(b.len());
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_known_system() {
        // M = [[4, 2], [2, 3]], b = [2, 1] -> x = M^-1 b = [0.5, 0] (by hand).
        let mut m = DMatrix::from_row_slice(2, 2, &[4.0, 2.0, 2.0, 3.0]);
        factor_in_place(&mut m, "m").expect("spd");
        let mut b = [2.0, 1.0];
        solve_in_place(&m, &mut b);
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15);
    }

    #[test]
    fn rejects_indefinite() {
        let mut m = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(matches!(
            factor_in_place(&mut m, "m"),
            Err(ModelError::NotPositiveDefinite { pivot: 1, .. })
        ));
    }
}
