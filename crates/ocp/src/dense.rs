//! In-place dense kernels on preallocated `DMatrix` storage.
//!
//! nalgebra's `cholesky()` and `lu()` consume their argument and build new storage; the
//! solver must not allocate once its workspace exists, so the factorisations and the
//! triangular solves it needs are written here on borrowed storage.

// Index loops mirror the textbook recurrences of the kernels, row and column at once.
#![allow(clippy::needless_range_loop)]

use nalgebra::DMatrix;

/// Overwrites the lower triangle of `a` with its Cholesky factor `L` (`a = L L'`), reading
/// only the lower triangle; the strict upper triangle is zeroed so that `a` is `L`.
/// Returns `false` (leaving `a` partly overwritten) when a pivot is not positive.
#[inline(always)]
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            let l = a[(j, k)];
            d -= l * l;
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        let inv = 1.0 / d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s * inv;
        }
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    true
}

/// Solves `L y = b` in place (`L` lower triangular, as left by [`cholesky_in_place`]).
#[inline(always)]
pub fn forward_solve(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Solves `L' y = b` in place.
#[inline(always)]
pub fn backward_solve(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Solves `L X = B` in place for every column of `b` (`L` lower triangular).
#[inline(always)]
pub fn forward_solve_columns(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    let n = l.nrows();
    for c in 0..b.ncols() {
        let col = b.column_mut(c);
        let col = col.data.into_slice_mut();
        for i in 0..n {
            let mut s = col[i];
            for k in 0..i {
                s -= l[(i, k)] * col[k];
            }
            col[i] = s / l[(i, i)];
        }
    }
}

/// Solves the square system `a x = b` in place by Gaussian elimination with partial
/// pivoting (`a` is destroyed, `b` becomes `x`). Only the leading `n x n` block of `a` and
/// the first `n` entries of `b` are used. Returns `false` on a zero pivot.
pub fn lu_solve_in_place(a: &mut DMatrix<f64>, n: usize, b: &mut [f64]) -> bool {
    for j in 0..n {
        let mut p = j;
        let mut best = a[(j, j)].abs();
        for i in j + 1..n {
            if a[(i, j)].abs() > best {
                best = a[(i, j)].abs();
                p = i;
            }
        }
        if best <= 0.0 || !best.is_finite() {
            return false;
        }
        if p != j {
            for c in 0..n {
                let t = a[(j, c)];
                a[(j, c)] = a[(p, c)];
                a[(p, c)] = t;
            }
            b.swap(j, p);
        }
        let piv = a[(j, j)];
        for i in j + 1..n {
            let f = a[(i, j)] / piv;
            if f != 0.0 {
                for c in j..n {
                    a[(i, c)] -= f * a[(j, c)];
                }
                b[i] -= f * b[j];
            }
        }
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for c in i + 1..n {
            s -= a[(i, c)] * b[c];
        }
        b[i] = s / a[(i, i)];
    }
    true
}

/// `y = M x` for a dense `M` (column-major) into a slice, without allocating.
#[inline(always)]
pub fn mat_vec(m: &DMatrix<f64>, x: &[f64], y: &mut [f64]) {
    mat_vec_scaled(m, 1.0, x, 0.0, y);
}

/// `y += alpha M x`.
#[inline(always)]
pub fn mat_vec_add(m: &DMatrix<f64>, alpha: f64, x: &[f64], y: &mut [f64]) {
    mat_vec_scaled(m, alpha, x, 1.0, y);
}

/// `y = beta y + alpha M x`, as a product with one column: four rows of `y` stay in
/// registers over all columns of `M`.
#[inline(always)]
fn mat_vec_scaled(m: &DMatrix<f64>, alpha: f64, x: &[f64], beta: f64, y: &mut [f64]) {
    let (rows, inner) = m.shape();
    debug_assert!(x.len() >= inner && y.len() >= rows);
    let blocks = Blocks {
        rows,
        cols: 1,
        inner,
        a: m.as_slice(),
        b: &x[..inner],
    };
    blocks.product(&mut y[..rows], alpha, beta, false);
}

/// `y += alpha M' x`.
#[inline(always)]
pub fn mat_tr_vec_add(m: &DMatrix<f64>, alpha: f64, x: &[f64], y: &mut [f64]) {
    let (r, c) = m.shape();
    for j in 0..c {
        let col = &m.as_slice()[j * r..(j + 1) * r];
        y[j] += alpha * dot(&x[..r], col);
    }
}

/// `x' M x` for a square `M`.
#[inline(always)]
pub fn quad_form(m: &DMatrix<f64>, x: &[f64]) -> f64 {
    let n = m.nrows();
    let mut s = 0.0;
    for j in 0..n {
        let col = &m.as_slice()[j * n..(j + 1) * n];
        let mut t = 0.0;
        for (xi, mij) in x[..n].iter().zip(col) {
            t += mij * xi;
        }
        s += t * x[j];
    }
    s
}

/// `C = A B` for column-major dense blocks. nalgebra's `gemm` on dynamic matrices calls
/// `matrixmultiply`, which allocates its packing buffers on every call; at these sizes
/// (14 x 21) packing does not pay.
#[inline(always)]
pub fn gemm_nn(c: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    let (rows, inner) = a.shape();
    let cols = b.ncols();
    debug_assert_eq!((c.nrows(), c.ncols(), b.nrows()), (rows, cols, inner));
    let blocks = Blocks {
        rows,
        cols,
        inner,
        a: a.as_slice(),
        b: b.as_slice(),
    };
    blocks.product(c.as_mut_slice(), 1.0, 0.0, false);
}

/// `C = beta C + alpha At B` where the result is known to be symmetric (`A'B = B'A`, as
/// for `[B A]' (P [B A])` and `W' W`), given `At` = `A'` stored explicitly: the lower
/// triangle (in tiles of four columns) is computed and mirrored, about half the
/// multiply-adds of the full product.
#[inline(always)]
pub fn gemm_symmetric(
    c: &mut DMatrix<f64>,
    alpha: f64,
    at: &DMatrix<f64>,
    b: &DMatrix<f64>,
    beta: f64,
) {
    let (dim, inner) = at.shape();
    debug_assert_eq!(
        (c.nrows(), c.ncols(), b.nrows(), b.ncols()),
        (dim, dim, inner, dim)
    );
    let blocks = Blocks {
        rows: dim,
        cols: dim,
        inner,
        a: at.as_slice(),
        b: b.as_slice(),
    };
    let sc = c.as_mut_slice();
    blocks.product(sc, alpha, beta, true);
    for j in 0..dim {
        for i in j + 1..dim {
            sc[i * dim + j] = sc[j * dim + i];
        }
    }
}

/// The operands of `C = beta C + alpha A B`, column-major, `A` is `rows x inner`.
struct Blocks<'a> {
    rows: usize,
    cols: usize,
    inner: usize,
    a: &'a [f64],
    b: &'a [f64],
}

impl Blocks<'_> {
    /// All of `C`, or (`lower`) the tiles on and below the diagonal. The product is
    /// formed in tiles of 4 (or 2, 1) rows x up to 4 columns held in registers over the
    /// whole inner dimension (an axpy per inner index loads and stores the column of `C`
    /// each time); each entry still sums its products in the order of the inner index,
    /// so the result does not depend on the tiling or the vector width.
    #[inline(always)]
    fn product(&self, c: &mut [f64], alpha: f64, beta: f64, lower: bool) {
        let mut j0 = 0;
        while j0 < self.cols {
            let w = (self.cols - j0).min(4);
            let mut i0 = if lower { j0 } else { 0 };
            while i0 + 4 <= self.rows {
                self.tiles::<4>(c, i0, j0, w, alpha, beta);
                i0 += 4;
            }
            if i0 + 2 <= self.rows {
                self.tiles::<2>(c, i0, j0, w, alpha, beta);
                i0 += 2;
            }
            if i0 < self.rows {
                self.tiles::<1>(c, i0, j0, w, alpha, beta);
            }
            j0 += w;
        }
    }

    #[inline(always)]
    fn tiles<const R: usize>(
        &self,
        c: &mut [f64],
        i0: usize,
        j0: usize,
        w: usize,
        alpha: f64,
        beta: f64,
    ) {
        match w {
            4 => self.tile::<R, 4>(c, i0, j0, alpha, beta),
            3 => self.tile::<R, 3>(c, i0, j0, alpha, beta),
            2 => self.tile::<R, 2>(c, i0, j0, alpha, beta),
            _ => self.tile::<R, 1>(c, i0, j0, alpha, beta),
        }
    }

    /// The `R x W` tile of `C` at `(i0, j0)`.
    #[inline(always)]
    fn tile<const R: usize, const W: usize>(
        &self,
        c: &mut [f64],
        i0: usize,
        j0: usize,
        alpha: f64,
        beta: f64,
    ) {
        let mut acc = [[0.0f64; R]; W];
        let bcols: [&[f64]; W] =
            std::array::from_fn(|jj| &self.b[(j0 + jj) * self.inner..(j0 + jj + 1) * self.inner]);
        for k in 0..self.inner {
            let ak = &self.a[k * self.rows + i0..k * self.rows + i0 + R];
            for jj in 0..W {
                let bk = bcols[jj][k];
                for ii in 0..R {
                    acc[jj][ii] += ak[ii] * bk;
                }
            }
        }
        for jj in 0..W {
            let cj = &mut c[(j0 + jj) * self.rows + i0..(j0 + jj) * self.rows + i0 + R];
            for ii in 0..R {
                cj[ii] = scaled(cj[ii], beta) + alpha * acc[jj][ii];
            }
        }
    }
}

/// `beta v`, with `beta = 0` meaning overwrite (whatever `v` holds).
#[inline(always)]
fn scaled(v: f64, beta: f64) -> f64 {
    if beta == 0.0 { 0.0 } else { beta * v }
}

/// Dot product of two equally long slices, with four partial sums: one running sum is a
/// chain of dependent additions, four let the additions overlap and vectorise (and give
/// the same result with SSE2 and AVX2, since the order of the additions is fixed here).
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_of_a_known_matrix() {
        // [[4, 2], [2, 3]] = L L' with L = [[2, 0], [1, sqrt(2)]] (by hand).
        let mut a = DMatrix::from_row_slice(2, 2, &[4.0, 2.0, 2.0, 3.0]);
        assert!(cholesky_in_place(&mut a));
        assert_eq!(a[(0, 0)], 2.0);
        assert_eq!(a[(1, 0)], 1.0);
        assert!((a[(1, 1)] - 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(a[(0, 1)], 0.0);
        let mut b = [2.0, 1.0 + 2f64.sqrt()];
        forward_solve(&a, &mut b);
        assert!((b[0] - 1.0).abs() < 1e-15 && (b[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn cholesky_rejects_an_indefinite_matrix() {
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(!cholesky_in_place(&mut a));
    }

    #[test]
    fn gemm_kernels_match_nalgebra_products() {
        // Products of small integer matrices are exact in floating point, so the kernels
        // must reproduce nalgebra's results bit for bit.
        let a = DMatrix::from_fn(5, 3, |i, j| (i as f64) - 2.0 * (j as f64));
        let b = DMatrix::from_fn(3, 7, |i, j| (i * j) as f64 - 1.0);
        let mut c = DMatrix::zeros(5, 7);
        gemm_nn(&mut c, &a, &b);
        assert_eq!(c, &a * &b);
        let mut s = DMatrix::from_element(3, 3, 1.0);
        gemm_symmetric(&mut s, -2.0, &a.transpose(), &a, 1.0);
        let want = DMatrix::from_element(3, 3, 1.0) - 2.0 * a.transpose() * &a;
        assert_eq!(s, want);
    }

    #[test]
    fn lu_solves_a_system_needing_a_pivot() {
        // [[0, 1], [1, 1]] x = [2, 3] has x = (1, 2).
        let mut a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 1.0]);
        let mut b = [2.0, 3.0];
        assert!(lu_solve_in_place(&mut a, 2, &mut b));
        assert!((b[0] - 1.0).abs() < 1e-15 && (b[1] - 2.0).abs() < 1e-15);
    }
}
