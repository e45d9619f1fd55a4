//! Small value shapes the schema accepts in more than one spelling.
//!
//! * [`FlexVec`]: a number (broadcast, or a 1-vector) or an array of numbers.
//! * [`Weight`]: a number (times the identity), a diagonal list, or a full matrix.
//! * [`CountRange`]: an exact count or `{ min = .., max = .. }`.

use std::fmt;

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

/// A number or a list of numbers.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum FlexVec {
    /// One number: broadcast to every component (bounds) or a 1-vector.
    Scalar(f64),
    /// One number per component.
    List(Vec<f64>),
}

impl FlexVec {
    /// The number of components given (1 for a scalar).
    pub(crate) fn given_len(&self) -> usize {
        match self {
            FlexVec::Scalar(_) => 1,
            FlexVec::List(v) => v.len(),
        }
    }

    /// Broadcast a scalar to `n` components; a list must already have `n`.
    pub(crate) fn broadcast(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            FlexVec::Scalar(x) => Some(vec![*x; n]),
            FlexVec::List(v) if v.len() == n => Some(v.clone()),
            FlexVec::List(_) => None,
        }
    }

    /// As a vector without broadcasting (a scalar is a 1-vector).
    pub(crate) fn to_vec(&self) -> Vec<f64> {
        match self {
            FlexVec::Scalar(x) => vec![*x],
            FlexVec::List(v) => v.clone(),
        }
    }
}

struct FlexVecVisitor;

impl<'de> Visitor<'de> for FlexVecVisitor {
    type Value = FlexVec;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a number or an array of numbers")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<FlexVec, E> {
        Ok(FlexVec::Scalar(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<FlexVec, E> {
        Ok(FlexVec::Scalar(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<FlexVec, E> {
        Ok(FlexVec::Scalar(v as f64))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FlexVec, A::Error> {
        let mut out = Vec::new();
        while let Some(x) = seq.next_element::<f64>()? {
            out.push(x);
        }
        Ok(FlexVec::List(out))
    }
}

impl<'de> Deserialize<'de> for FlexVec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(FlexVecVisitor)
    }
}

/// A weight matrix as written: `2.0` (= 2 I), `[1, 2]` (diagonal) or `[[..], [..]]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Weight {
    /// A multiple of the identity.
    Scalar(f64),
    /// The diagonal.
    Diagonal(Vec<f64>),
    /// Rows of a full matrix.
    Full(Vec<Vec<f64>>),
}

struct WeightVisitor;

impl<'de> Visitor<'de> for WeightVisitor {
    type Value = Weight;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a number, a diagonal (array of numbers) or a matrix (array of rows)")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Weight, E> {
        Ok(Weight::Scalar(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Weight, E> {
        Ok(Weight::Scalar(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Weight, E> {
        Ok(Weight::Scalar(v as f64))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Weight, A::Error> {
        let mut nums = Vec::new();
        let mut rows = Vec::new();
        // An element is a number (of a diagonal) or an array of numbers (a matrix row).
        while let Some(item) = seq.next_element::<FlexVec>()? {
            match item {
                FlexVec::Scalar(x) => nums.push(x),
                FlexVec::List(r) => rows.push(r),
            }
        }
        match (nums.is_empty(), rows.is_empty()) {
            (false, false) => Err(de::Error::custom(
                "mixes numbers and rows: write a diagonal [q1, q2] or a matrix [[..], [..]]",
            )),
            (true, false) => Ok(Weight::Full(rows)),
            _ => Ok(Weight::Diagonal(nums)),
        }
    }
}

impl<'de> Deserialize<'de> for Weight {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(WeightVisitor)
    }
}

/// An allowed range of a count: exact (`failures = 1`) or `{ min = 1, max = 3 }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CountRange {
    /// Smallest allowed count.
    pub min: u64,
    /// Largest allowed count (`None`: unbounded).
    pub max: Option<u64>,
}

impl CountRange {
    /// Whether `count` lies in the range.
    pub fn contains(&self, count: u64) -> bool {
        count >= self.min && self.max.is_none_or(|m| count <= m)
    }
}

impl fmt::Display for CountRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.max {
            Some(max) if max == self.min => write!(f, "exactly {max}"),
            Some(max) => write!(f, "between {} and {max}", self.min),
            None => write!(f, "at least {}", self.min),
        }
    }
}

struct CountRangeVisitor;

fn count_from_i64<E: de::Error>(v: i64) -> Result<u64, E> {
    u64::try_from(v).map_err(|_| E::custom(format!("a count cannot be negative, got {v}")))
}

impl<'de> Visitor<'de> for CountRangeVisitor {
    type Value = CountRange;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a count (integer) or a table { min = .., max = .. }")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<CountRange, E> {
        let n = count_from_i64(v)?;
        Ok(CountRange {
            min: n,
            max: Some(n),
        })
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<CountRange, E> {
        Ok(CountRange {
            min: v,
            max: Some(v),
        })
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<CountRange, A::Error> {
        let mut min: Option<u64> = None;
        let mut max: Option<u64> = None;
        while let Some(key) = map.next_key::<String>()? {
            let value: i64 = map.next_value()?;
            let value = count_from_i64(value)?;
            match key.as_str() {
                "min" if min.is_none() => min = Some(value),
                "max" if max.is_none() => max = Some(value),
                "min" | "max" => {
                    return Err(de::Error::custom(format!("`{key}` given twice")));
                }
                other => return Err(de::Error::unknown_field(other, &["min", "max"])),
            }
        }
        if min.is_none() && max.is_none() {
            return Err(de::Error::custom(
                "a count range needs `min`, `max` or both",
            ));
        }
        let range = CountRange {
            min: min.unwrap_or(0),
            max,
        };
        if let Some(max) = range.max
            && max < range.min
        {
            return Err(de::Error::custom(format!(
                "min = {} is larger than max = {max}",
                range.min
            )));
        }
        Ok(range)
    }
}

impl<'de> Deserialize<'de> for CountRange {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(CountRangeVisitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Holder {
        w: Weight,
        v: FlexVec,
        c: CountRange,
    }

    fn holder(src: &str) -> Result<Holder, toml::de::Error> {
        toml::from_str(src)
    }

    #[test]
    fn weights_in_three_spellings() {
        let h = holder("w = 2\nv = 1\nc = 3").map_err(|e| e.to_string());
        assert!(
            matches!(h, Ok(Holder { w: Weight::Scalar(2.0), v: FlexVec::Scalar(1.0), c }) if c == CountRange { min: 3, max: Some(3) })
        );
        let h = holder("w = [1, 2.5]\nv = [1, 2]\nc = { min = 1 }").map_err(|e| e.to_string());
        assert!(
            matches!(h, Ok(Holder { w: Weight::Diagonal(d), c, .. }) if d == vec![1.0, 2.5] && c.max.is_none() && c.min == 1)
        );
        let h = holder("w = [[1, 0], [0, 1]]\nv = []\nc = { max = 2 }").map_err(|e| e.to_string());
        assert!(matches!(h, Ok(Holder { w: Weight::Full(r), .. }) if r.len() == 2));
    }

    #[test]
    fn bad_shapes_are_errors() {
        assert!(holder("w = [1, [0, 1]]\nv = 1\nc = 1").is_err());
        assert!(holder("w = 1\nv = 1\nc = -1").is_err());
        assert!(holder("w = 1\nv = 1\nc = { min = 3, max = 1 }").is_err());
        assert!(holder("w = 1\nv = 1\nc = { lo = 3 }").is_err());
        assert!(holder("w = 1\nv = \"a\"\nc = 1").is_err());
    }

    #[test]
    fn count_range_contains() {
        let r = CountRange {
            min: 1,
            max: Some(2),
        };
        assert!(!r.contains(0) && r.contains(1) && r.contains(2) && !r.contains(3));
        let open = CountRange { min: 1, max: None };
        assert!(open.contains(1_000_000));
    }
}
