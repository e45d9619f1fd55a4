//! Validated numerics: an [`Interval`] type with outward rounding and a forward-mode
//! [`Dual`] number whose value and tangent components are intervals.
//!
//! Every arithmetic result is rounded outward by one ulp on each side
//! (`f64::next_down` / `f64::next_up`): IEEE round-to-nearest puts the exact result within
//! half an ulp of the computed one, so the widened interval encloses every exact result of
//! the operation on members of the operands. `sin`/`cos` use the platform's `sin_cos`
//! (accurate to about one ulp) widened by [`TRIG_MARGIN`], with the extrema `±1` included
//! whenever a critical point `pi/2 + k pi` (sine) or `k pi` (cosine) may lie in the
//! argument interval. Division by an interval that contains 0 is an error, not a panic.
//!
//! [`Scalar`] is the arithmetic the interval robot dynamics
//! ([`crate::interval_dynamics`]) are generic over; both types implement it.
//!
//! This is not a hot path: [`Dual`] is a fixed-capacity `Copy` type (tangent dimension up to
//! [`DUAL_CAPACITY`]), so no operation allocates.

use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::{Add, Mul, Neg, Sub};

use crate::error::ModelError;

/// Absolute widening of `sin`/`cos` values beyond the outward rounding (4 ulps of 1).
pub const TRIG_MARGIN: f64 = 4.0 * f64::EPSILON;

/// The largest tangent dimension of a [`Dual`] (`2 * dof` of the robot).
pub const DUAL_CAPACITY: usize = 16;

/// A closed interval `[lo, hi]` of reals (`lo <= hi`; infinite ends allowed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    lo: f64,
    hi: f64,
}

#[inline]
fn down(v: f64) -> f64 {
    if v.is_nan() {
        f64::NEG_INFINITY
    } else {
        v.next_down()
    }
}

#[inline]
fn up(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v.next_up()
    }
}

impl Interval {
    /// `[0, 0]`.
    pub const ZERO: Interval = Interval { lo: 0.0, hi: 0.0 };
    /// `[-inf, inf]`.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// `[lo, hi]`; an error when `lo > hi` or either end is NaN.
    pub fn new(lo: f64, hi: f64) -> Result<Self, ModelError> {
        if lo <= hi {
            Ok(Interval { lo, hi })
        } else {
            Err(ModelError::Numerical {
                what: "Interval::new",
                fault: format!("[{lo}, {hi}] is empty or NaN"),
            })
        }
    }

    /// The degenerate interval `[v, v]` (NaN gives [`Interval::ENTIRE`]).
    pub fn point(v: f64) -> Self {
        if v.is_nan() {
            Self::ENTIRE
        } else {
            Interval { lo: v, hi: v }
        }
    }

    /// `[c - r, c + r]` rounded outward (`r >= 0`; a negative or NaN `r` gives `ENTIRE`).
    pub fn centered(c: f64, r: f64) -> Self {
        if r >= 0.0 && !c.is_nan() {
            Interval {
                lo: down(c - r),
                hi: up(c + r),
            }
        } else {
            Self::ENTIRE
        }
    }

    /// Lower end.
    pub fn lo(&self) -> f64 {
        self.lo
    }

    /// Upper end.
    pub fn hi(&self) -> f64 {
        self.hi
    }

    /// Midpoint (finite intervals).
    pub fn mid(&self) -> f64 {
        0.5 * self.lo + 0.5 * self.hi
    }

    /// Width `hi - lo` rounded up.
    pub fn width(&self) -> f64 {
        up(self.hi - self.lo)
    }

    /// Magnitude `max |x|` over the interval.
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// Whether `v` is a member.
    pub fn contains(&self, v: f64) -> bool {
        (self.lo..=self.hi).contains(&v)
    }

    /// Whether `v` is within `tol` of the interval.
    pub fn contains_near(&self, v: f64, tol: f64) -> bool {
        (self.lo - tol..=self.hi + tol).contains(&v)
    }

    /// Whether both ends are finite.
    pub fn is_finite(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    /// The smallest interval containing both.
    pub fn hull(&self, o: &Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// `self * c` for an exact constant `c`.
    #[inline]
    pub fn scale(self, c: f64) -> Interval {
        if c == 0.0 && self.is_finite() {
            return Interval::ZERO;
        }
        let (a, b) = (self.lo * c, self.hi * c);
        if a.is_nan() || b.is_nan() {
            return Interval::ENTIRE;
        }
        Interval {
            lo: down(a.min(b)),
            hi: up(a.max(b)),
        }
    }

    /// `self / d`; an error when `d` contains 0.
    pub fn checked_div(self, d: Interval) -> Result<Interval, ModelError> {
        if d.lo <= 0.0 && d.hi >= 0.0 {
            return Err(ModelError::Numerical {
                what: "interval division",
                fault: format!("divisor [{:e}, {:e}] contains 0", d.lo, d.hi),
            });
        }
        let c = [
            self.lo / d.lo,
            self.lo / d.hi,
            self.hi / d.lo,
            self.hi / d.hi,
        ];
        if c.iter().any(|v| v.is_nan()) {
            return Ok(Interval::ENTIRE);
        }
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(Interval {
            lo: down(lo),
            hi: up(hi),
        })
    }

    /// Enclosures of `(sin, cos)` over the interval.
    pub fn sin_cos(self) -> (Interval, Interval) {
        let full = Interval { lo: -1.0, hi: 1.0 };
        if !self.is_finite() || self.hi - self.lo >= 6.0 {
            return (full, full);
        }
        let (s0, c0) = self.lo.sin_cos();
        let (s1, c1) = self.hi.sin_cos();
        let mut s = (s0.min(s1), s0.max(s1));
        let mut c = (c0.min(c1), c0.max(c1));
        // Critical points are included when within a (generous) tolerance of the interval:
        // including one only widens the enclosure.
        let near = |t: f64| {
            let tol = 1e-12 * (1.0 + t.abs());
            (self.lo - tol..=self.hi + tol).contains(&t)
        };
        let k0 = ((self.lo - FRAC_PI_2) / PI).floor() as i64 - 1;
        let k1 = ((self.hi - FRAC_PI_2) / PI).ceil() as i64 + 1;
        for k in k0..=k1 {
            if near(FRAC_PI_2 + k as f64 * PI) {
                if k.rem_euclid(2) == 0 {
                    s.1 = 1.0;
                } else {
                    s.0 = -1.0;
                }
            }
        }
        let k0 = (self.lo / PI).floor() as i64 - 1;
        let k1 = (self.hi / PI).ceil() as i64 + 1;
        for k in k0..=k1 {
            if near(k as f64 * PI) {
                if k.rem_euclid(2) == 0 {
                    c.1 = 1.0;
                } else {
                    c.0 = -1.0;
                }
            }
        }
        let widen = |(a, b): (f64, f64)| Interval {
            lo: down(a - TRIG_MARGIN).max(-1.0),
            hi: up(b + TRIG_MARGIN).min(1.0),
        };
        (widen(s), widen(c))
    }
}

impl Add for Interval {
    type Output = Interval;
    #[inline]
    fn add(self, o: Interval) -> Interval {
        Interval {
            lo: down(self.lo + o.lo),
            hi: up(self.hi + o.hi),
        }
    }
}

impl Sub for Interval {
    type Output = Interval;
    #[inline]
    fn sub(self, o: Interval) -> Interval {
        Interval {
            lo: down(self.lo - o.hi),
            hi: up(self.hi - o.lo),
        }
    }
}

impl Neg for Interval {
    type Output = Interval;
    #[inline]
    fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

impl Mul for Interval {
    type Output = Interval;
    #[inline]
    fn mul(self, o: Interval) -> Interval {
        if self.lo == self.hi {
            return o.scale(self.lo);
        }
        if o.lo == o.hi {
            return self.scale(o.lo);
        }
        let c = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        if c.iter().any(|v| v.is_nan()) {
            return Interval::ENTIRE;
        }
        let lo = c[0].min(c[1]).min(c[2].min(c[3]));
        let hi = c[0].max(c[1]).max(c[2].max(c[3]));
        Interval {
            lo: down(lo),
            hi: up(hi),
        }
    }
}

/// The arithmetic the interval dynamics are generic over.
pub trait Scalar:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// A constant enclosed by `i` (zero tangent for duals).
    fn from_interval(i: Interval) -> Self;
    /// The exact constant `v`.
    fn cst(v: f64) -> Self {
        Self::from_interval(Interval::point(v))
    }
    /// `self * c` for an exact constant `c`.
    fn scale(self, c: f64) -> Self;
    /// `(sin, cos)`.
    fn sin_cos(self) -> (Self, Self);
    /// `self / d`; an error when `d` may be 0.
    fn try_div(self, d: Self) -> Result<Self, ModelError>;
    /// The value enclosure.
    fn value(&self) -> Interval;
}

impl Scalar for Interval {
    fn from_interval(i: Interval) -> Self {
        i
    }
    fn scale(self, c: f64) -> Self {
        Interval::scale(self, c)
    }
    fn sin_cos(self) -> (Self, Self) {
        Interval::sin_cos(self)
    }
    fn try_div(self, d: Self) -> Result<Self, ModelError> {
        Interval::checked_div(self, d)
    }
    fn value(&self) -> Interval {
        *self
    }
}

/// A forward-mode dual number `v + sum_i d_i eps_i` with interval components: `d` encloses
/// the gradient of the value with respect to the seeded variables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual {
    v: Interval,
    d: [Interval; DUAL_CAPACITY],
    len: usize,
}

impl Dual {
    /// A constant (zero tangent).
    pub fn constant(v: Interval) -> Self {
        Dual {
            v,
            d: [Interval::ZERO; DUAL_CAPACITY],
            len: 0,
        }
    }

    /// The variable `index` of `dim` seeded variables, with value range `v` (tangent `e_index`).
    pub fn variable(v: Interval, index: usize, dim: usize) -> Result<Self, ModelError> {
        if dim > DUAL_CAPACITY || index >= dim {
            return Err(ModelError::Numerical {
                what: "Dual::variable",
                fault: format!(
                    "variable {index} of {dim}: the tangent capacity is {DUAL_CAPACITY}"
                ),
            });
        }
        let mut d = [Interval::ZERO; DUAL_CAPACITY];
        d[index] = Interval::point(1.0);
        Ok(Dual { v, d, len: dim })
    }

    /// Value and tangent given explicitly (`tangent.len() <= DUAL_CAPACITY`).
    pub fn with_tangent(v: Interval, tangent: &[Interval]) -> Result<Self, ModelError> {
        if tangent.len() > DUAL_CAPACITY {
            return Err(ModelError::Numerical {
                what: "Dual::with_tangent",
                fault: format!(
                    "tangent dimension {} exceeds the capacity {DUAL_CAPACITY}",
                    tangent.len()
                ),
            });
        }
        let mut d = [Interval::ZERO; DUAL_CAPACITY];
        d[..tangent.len()].copy_from_slice(tangent);
        Ok(Dual {
            v,
            d,
            len: tangent.len(),
        })
    }

    /// The value enclosure.
    pub fn val(&self) -> Interval {
        self.v
    }

    /// The tangent enclosure (length = the seeded dimension; empty for constants).
    pub fn tangent(&self) -> &[Interval] {
        &self.d[..self.len]
    }

    /// Tangent component `i` (zero beyond the seeded dimension).
    pub fn tangent_at(&self, i: usize) -> Interval {
        self.d.get(i).copied().unwrap_or(Interval::ZERO)
    }
}

impl Add for Dual {
    type Output = Dual;
    #[inline]
    fn add(self, o: Dual) -> Dual {
        let len = self.len.max(o.len);
        let mut d = [Interval::ZERO; DUAL_CAPACITY];
        for (i, di) in d.iter_mut().enumerate().take(len) {
            *di = match (i < self.len, i < o.len) {
                (true, true) => self.d[i] + o.d[i],
                (true, false) => self.d[i],
                _ => o.d[i],
            };
        }
        Dual {
            v: self.v + o.v,
            d,
            len,
        }
    }
}

impl Neg for Dual {
    type Output = Dual;
    #[inline]
    fn neg(self) -> Dual {
        let mut d = self.d;
        d.iter_mut().take(self.len).for_each(|x| *x = -*x);
        Dual {
            v: -self.v,
            d,
            len: self.len,
        }
    }
}

impl Sub for Dual {
    type Output = Dual;
    #[inline]
    fn sub(self, o: Dual) -> Dual {
        self + (-o)
    }
}

impl Mul for Dual {
    type Output = Dual;
    #[inline]
    fn mul(self, o: Dual) -> Dual {
        let len = self.len.max(o.len);
        let mut d = [Interval::ZERO; DUAL_CAPACITY];
        for (i, di) in d.iter_mut().enumerate().take(len) {
            *di = match (i < self.len, i < o.len) {
                (true, true) => self.v * o.d[i] + o.v * self.d[i],
                (true, false) => o.v * self.d[i],
                _ => self.v * o.d[i],
            };
        }
        Dual {
            v: self.v * o.v,
            d,
            len,
        }
    }
}

impl Scalar for Dual {
    fn from_interval(i: Interval) -> Self {
        Dual::constant(i)
    }
    fn scale(self, c: f64) -> Self {
        let mut d = self.d;
        d.iter_mut().take(self.len).for_each(|x| *x = x.scale(c));
        Dual {
            v: self.v.scale(c),
            d,
            len: self.len,
        }
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        let mut ds = self.d;
        let mut dc = self.d;
        for ((a, b), d) in ds.iter_mut().zip(dc.iter_mut()).zip(&self.d).take(self.len) {
            *a = c * *d;
            *b = -(s * *d);
        }
        (
            Dual {
                v: s,
                d: ds,
                len: self.len,
            },
            Dual {
                v: c,
                d: dc,
                len: self.len,
            },
        )
    }
    fn try_div(self, o: Self) -> Result<Self, ModelError> {
        let v = self.v.checked_div(o.v)?;
        let len = self.len.max(o.len);
        let mut d = [Interval::ZERO; DUAL_CAPACITY];
        for (i, di) in d.iter_mut().enumerate().take(len) {
            // (a / b)' = (a' - (a/b) b') / b
            let num = match (i < self.len, i < o.len) {
                (true, true) => self.d[i] - v * o.d[i],
                (true, false) => self.d[i],
                _ => -(v * o.d[i]),
            };
            *di = num.checked_div(o.v)?;
        }
        Ok(Dual { v, d, len })
    }
    fn value(&self) -> Interval {
        self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_include_extrema() {
        // [1, 2] contains pi/2: sin reaches 1 there (theory).
        let (s, c) = Interval { lo: 1.0, hi: 2.0 }.sin_cos();
        assert_eq!(s.hi, 1.0);
        assert!(s.contains(2.0_f64.sin()) && s.contains(1.0_f64.sin()));
        assert!(c.contains(1.0_f64.cos()) && c.contains(2.0_f64.cos()));
        assert!(c.lo < 2.0_f64.cos() && c.hi > 1.0_f64.cos());
        // [3, 3.5] contains pi: cos reaches -1.
        let (_, c) = Interval { lo: 3.0, hi: 3.5 }.sin_cos();
        assert_eq!(c.lo, -1.0);
    }

    #[test]
    fn division_by_zero_interval_is_an_error() {
        let a = Interval::point(1.0);
        assert!(a.checked_div(Interval { lo: -1.0, hi: 1.0 }).is_err());
        assert!(a.checked_div(Interval::ZERO).is_err());
        let q = a
            .checked_div(Interval::point(3.0))
            .unwrap_or(Interval::ENTIRE);
        assert!(q.contains(1.0 / 3.0) && q.width() < 1e-15);
    }
}
