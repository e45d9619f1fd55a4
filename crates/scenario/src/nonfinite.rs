//! Serde for `f64` summary fields that may be non-finite.
//!
//! JSON has no NaN or infinity: `serde_json` writes them as `null` and then cannot read
//! `null` back into an `f64`, so a diverged run's summary (final norm `inf`, a norm `NaN`
//! when the final state never came) could not be read by the supervisor that prints it.
//! Here a finite value is a JSON number as before; `NaN`, `inf` and `-inf` are the strings
//! `"NaN"`, `"inf"` and `"-inf"`, and reading also takes `null` as `NaN` (summaries
//! written before this encoding).

use serde::de::{self, Visitor};
use serde::{Deserializer, Serializer};

/// The string a non-finite value is written as.
pub fn word(v: f64) -> &'static str {
    if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// Writes `v` as a number, or as `"NaN"`, `"inf"`, `"-inf"`.
pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else {
        s.serialize_str(word(*v))
    }
}

/// Reads a number, one of the three words, or `null` (as `NaN`).
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    d.deserialize_any(F64Visitor)
}

struct F64Visitor;

impl Visitor<'_> for F64Visitor {
    type Value = f64;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a number, \"NaN\", \"inf\", \"-inf\" or null")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_unit<E: de::Error>(self) -> Result<f64, E> {
        Ok(f64::NAN)
    }
    fn visit_none<E: de::Error>(self) -> Result<f64, E> {
        Ok(f64::NAN)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            "NaN" | "nan" => Ok(f64::NAN),
            "inf" | "+inf" | "Infinity" => Ok(f64::INFINITY),
            "-inf" | "-Infinity" => Ok(f64::NEG_INFINITY),
            other => Err(E::invalid_value(de::Unexpected::Str(other), &self)),
        }
    }
}

/// The same for `Option<f64>` (`null` is `None`).
pub mod option {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `None` as `null`, a value as [`super::serialize`] does.
    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => super::serialize(v, s),
            None => s.serialize_none(),
        }
    }

    /// Reads `null` as `None`, anything else as [`super::deserialize`] does.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        #[derive(Deserialize)]
        struct Wrap(#[serde(deserialize_with = "super::deserialize")] f64);
        Ok(Option::<Wrap>::deserialize(d)?.map(|w| w.0))
    }
}

/// The same for `Vec<f64>`.
pub mod vec {
    use serde::ser::SerializeSeq;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Wrap(
        #[serde(
            serialize_with = "super::serialize",
            deserialize_with = "super::deserialize"
        )]
        f64,
    );

    /// Writes each value as [`super::serialize`] does.
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(v.len()))?;
        for x in v {
            seq.serialize_element(&Wrap(*x))?;
        }
        seq.end()
    }

    /// Reads each value as [`super::deserialize`] does.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Wrap>::deserialize(d)?
            .into_iter()
            .map(|w| w.0)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct S {
        #[serde(with = "super")]
        a: f64,
        #[serde(with = "super::option")]
        b: Option<f64>,
        #[serde(with = "super::vec")]
        c: Vec<f64>,
    }

    #[test]
    fn non_finite_values_round_trip_through_json() {
        let s = S {
            a: f64::INFINITY,
            b: Some(f64::NAN),
            c: vec![1.5, f64::NEG_INFINITY],
        };
        let text = serde_json::to_string(&s).expect("serialize");
        assert_eq!(text, r#"{"a":"inf","b":"NaN","c":[1.5,"-inf"]}"#);
        let back: S = serde_json::from_str(&text).expect("deserialize");
        assert_eq!(back.a, f64::INFINITY);
        assert!(back.b.is_some_and(f64::is_nan));
        assert_eq!(back.c[0], 1.5);
        assert_eq!(back.c[1], f64::NEG_INFINITY);
    }

    #[test]
    fn null_reads_as_nan_and_finite_numbers_stay_numbers() {
        let back: S = serde_json::from_str(r#"{"a":null,"b":null,"c":[2]}"#).expect("read");
        assert!(back.a.is_nan());
        assert_eq!(back.b, None);
        assert_eq!(back.c, vec![2.0]);
        let text = serde_json::to_string(&S {
            a: 0.25,
            b: None,
            c: vec![],
        })
        .expect("serialize");
        assert_eq!(text, r#"{"a":0.25,"b":null,"c":[]}"#);
    }

    #[test]
    fn an_unknown_word_is_an_error() {
        assert!(serde_json::from_str::<S>(r#"{"a":"big","b":null,"c":[]}"#).is_err());
    }
}
