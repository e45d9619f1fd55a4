//! Certified maximisation of a smooth function over a box (branch and bound).
//!
//! For `phi` with a gradient that is Lipschitz with constant `lg` on the box, on a sub-box
//! with centre `c` and half-widths `r`:
//! `phi(x) <= phi(c) + sum_j |d phi(c)/dx_j| r_j + (lg/2) ||r||_2^2` (Taylor with remainder),
//! and `phi(c)` is attained. Splitting the box with the largest upper bound along its
//! widest side until the gap closes yields `[lower, upper]` with the true maximum inside.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Result of a certified maximisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CertifiedMax {
    /// A value attained in the box (at a sub-box centre).
    pub lower: f64,
    /// A guaranteed upper bound of the maximum.
    pub upper: f64,
    /// Sub-boxes examined.
    pub boxes: usize,
}

struct Node {
    upper: f64,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.upper == o.upper
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        self.upper.total_cmp(&o.upper)
    }
}

/// Maximise `f` over the box `[lo, hi]`. `f(x, grad)` returns `phi(x)` and writes the
/// gradient; `lg` is a Lipschitz constant of the gradient on the box (2-norm).
/// Stops when `upper - lower <= tol` or after `max_boxes` evaluations.
pub fn certified_max(
    mut f: impl FnMut(&[f64], &mut [f64]) -> f64,
    lg: f64,
    lo: &[f64],
    hi: &[f64],
    tol: f64,
    max_boxes: usize,
) -> CertifiedMax {
    let n = lo.len().min(hi.len());
    let (lo, hi) = (&lo[..n], &hi[..n]);
    let mut grad = vec![0.0; n];
    let mut centre = vec![0.0; n];
    let mut best = f64::NEG_INFINITY;
    let mut boxes = 0usize;
    let mut bound = |lo: &[f64], hi: &[f64], best: &mut f64, boxes: &mut usize| -> f64 {
        let mut r2 = 0.0;
        for j in 0..n {
            centre[j] = 0.5 * (lo[j] + hi[j]);
            let r = 0.5 * (hi[j] - lo[j]);
            r2 += r * r;
        }
        let v = f(&centre, &mut grad);
        *boxes += 1;
        *best = best.max(v);
        let mut ub = v + 0.5 * lg * r2;
        for j in 0..n {
            ub += grad[j].abs() * 0.5 * (hi[j] - lo[j]);
        }
        if ub.is_nan() { f64::INFINITY } else { ub }
    };
    let mut heap = BinaryHeap::new();
    let u0 = bound(lo, hi, &mut best, &mut boxes);
    heap.push(Node {
        upper: u0,
        lo: lo.to_vec(),
        hi: hi.to_vec(),
    });
    let mut upper = u0;
    while let Some(node) = heap.pop() {
        upper = node.upper;
        if upper - best <= tol || boxes >= max_boxes {
            heap.push(node);
            break;
        }
        let split = (0..n)
            .max_by(|&a, &b| (node.hi[a] - node.lo[a]).total_cmp(&(node.hi[b] - node.lo[b])))
            .unwrap_or(0);
        let mid = 0.5 * (node.lo[split] + node.hi[split]);
        let mut left_hi = node.hi.clone();
        left_hi[split] = mid;
        let mut right_lo = node.lo.clone();
        right_lo[split] = mid;
        let ul = bound(&node.lo, &left_hi, &mut best, &mut boxes);
        let ur = bound(&right_lo, &node.hi, &mut best, &mut boxes);
        heap.push(Node {
            upper: ul,
            lo: node.lo.clone(),
            hi: left_hi,
        });
        heap.push(Node {
            upper: ur,
            lo: right_lo,
            hi: node.hi,
        });
    }
    if let Some(top) = heap.peek() {
        upper = top.upper;
    }
    CertifiedMax {
        lower: best,
        upper: upper.max(best),
        boxes,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn max_of_square_on_interval_is_quarter() {
        // max x^2 on [-0.5, 0.5] = 0.25 (closed form); gradient 2x has Lipschitz constant 2.
        let m = certified_max(
            |x, g| {
                g[0] = 2.0 * x[0];
                x[0] * x[0]
            },
            2.0,
            &[-0.5],
            &[0.5],
            1e-10,
            100_000,
        );
        assert!(m.lower <= 0.25 + 1e-15 && m.upper >= 0.25 - 1e-15);
        assert!(m.upper - 0.25 < 1e-9, "{m:?}");
    }
}
