//! Percentiles of samples.

/// The nearest-rank `q`-quantile of `sorted` (ascending): the smallest sample with at
/// least a fraction `q` of the samples at or below it, `sorted[ceil(q n) - 1]`, clamped
/// to the first and the last sample (so `q <= 1/n` gives the minimum, `q >= 1` the
/// maximum, and a NaN `q` the minimum).
///
/// `None` when there are no samples: what an empty sample reports (zero, NaN, nothing)
/// is each report's own documented choice, and stays visible where the report is made.
///
/// Nearest rank returns a sample, never an interpolation, so it applies to integer
/// samples (nanoseconds) as well as to floating-point ones.
pub fn nearest_rank<T: Copy>(sorted: &[T], q: f64) -> Option<T> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    // `as usize` saturates: a NaN or negative product gives 0, a huge one usize::MAX.
    let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
    sorted.get(rank - 1).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_of_one_to_a_hundred() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(nearest_rank(&v, 0.5), Some(50));
        assert_eq!(nearest_rank(&v, 0.99), Some(99));
        assert_eq!(nearest_rank(&v, 0.999), Some(100));
        assert_eq!(nearest_rank(&v, 0.0), Some(1));
        assert_eq!(nearest_rank(&v, f64::NAN), Some(1));
        assert_eq!(nearest_rank(&v, 7.0), Some(100));
        assert_eq!(nearest_rank::<f64>(&[], 0.5), None);
        assert_eq!(nearest_rank(&[1.0, 2.0, 3.0, 4.0], 0.5), Some(2.0));
    }
}
