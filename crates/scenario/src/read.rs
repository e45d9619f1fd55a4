//! Reading the parsed TOML document into the raw schema, keeping each fault's kind.
//!
//! toml's own deserializer turns every serde error into a message string
//! (`toml::de::Error` keeps only the text and a span), so telling an unknown key from a
//! missing one or a wrong type would mean reading the English message back. Here the
//! spanned document toml parsed ([`DeTable`]) is fed to serde through serde's generic
//! value deserializers with an error type of our own, [`Fault`]: each of serde's error
//! constructors (`unknown_field`, `missing_field`, `invalid_type`, ...) records its
//! kind and the key it names. `serde_path_to_error` records the path to the failing
//! key, and the document's spans give its position.
//!
//! The deserializer mirrors toml's (`toml::de::ValueDeserializer`): the same visitor
//! calls for the same values, so the messages are the ones toml would give, and
//! `toml::Spanned` / `toml::Table` fields read as they do through toml.

use std::fmt;
use std::ops::Range;

use serde::de::value::{MapAccessDeserializer, MapDeserializer, SeqDeserializer};
use serde::de::{self, IntoDeserializer, Visitor};
use toml::Spanned;
use toml::de::{DeFloat, DeInteger, DeTable, DeValue};

/// What serde refused, as told by the error constructor it called.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum FaultKind {
    /// A key the schema does not have (the key as written).
    UnknownField(String),
    /// A required key is absent (the key the schema wants).
    MissingField(String),
    /// A string that is none of the accepted words.
    UnknownVariant,
    /// A value of the wrong TOML type.
    WrongType,
    /// Any other refusal (a custom check of the schema's own types, a bad length, ...).
    BadValue,
}

/// serde's error while reading the document: its kind and serde's own message.
#[derive(Debug)]
pub(crate) struct Fault {
    pub(crate) kind: FaultKind,
    pub(crate) message: String,
}

impl Fault {
    /// The message is rendered by `serde::de::value::Error`, whose constructors are
    /// serde's defaults: the same text toml's error would carry.
    fn with(kind: FaultKind, rendered: de::value::Error) -> Self {
        Self {
            kind,
            message: rendered.to_string(),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Fault {}

impl de::Error for Fault {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self {
            kind: FaultKind::BadValue,
            message: msg.to_string(),
        }
    }

    fn invalid_type(unexp: de::Unexpected<'_>, exp: &dyn de::Expected) -> Self {
        Self::with(
            FaultKind::WrongType,
            de::value::Error::invalid_type(unexp, exp),
        )
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        Self::with(
            FaultKind::UnknownVariant,
            de::value::Error::unknown_variant(variant, expected),
        )
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        Self::with(
            FaultKind::UnknownField(field.to_owned()),
            de::value::Error::unknown_field(field, expected),
        )
    }

    fn missing_field(field: &'static str) -> Self {
        Self::with(
            FaultKind::MissingField(field.to_owned()),
            de::value::Error::missing_field(field),
        )
    }
}

/// One value of the spanned document, as a serde deserializer.
pub(crate) struct Node<'i> {
    value: DeValue<'i>,
    span: Range<usize>,
}

impl<'i> Node<'i> {
    /// The whole document.
    pub(crate) fn root(table: Spanned<DeTable<'i>>) -> Self {
        let span = table.span();
        Self {
            value: DeValue::Table(table.into_inner()),
            span,
        }
    }
}

impl<'i> From<Spanned<DeValue<'i>>> for Node<'i> {
    fn from(value: Spanned<DeValue<'i>>) -> Self {
        let span = value.span();
        Self {
            value: value.into_inner(),
            span,
        }
    }
}

impl<'de> IntoDeserializer<'de, Fault> for Node<'de> {
    type Deserializer = Self;

    fn into_deserializer(self) -> Self {
        self
    }
}

/// A table's entries as serde map entries (keys as strings, values as nodes).
fn entries(
    table: DeTable<'_>,
) -> MapDeserializer<'_, impl Iterator<Item = (std::borrow::Cow<'_, str>, Node<'_>)>, Fault> {
    MapDeserializer::new(
        table
            .into_iter()
            .map(|(key, value)| (key.into_inner(), Node::from(value))),
    )
}

/// An integer in the narrowest type toml would hand it in.
fn visit_integer<'de, V: Visitor<'de>>(i: &DeInteger<'_>, visitor: V) -> Result<V::Value, Fault> {
    let (digits, radix) = (i.as_str(), i.radix());
    if let Ok(v) = i64::from_str_radix(digits, radix) {
        visitor.visit_i64(v)
    } else if let Ok(v) = u64::from_str_radix(digits, radix) {
        visitor.visit_u64(v)
    } else if let Ok(v) = i128::from_str_radix(digits, radix) {
        visitor.visit_i128(v)
    } else if let Ok(v) = u128::from_str_radix(digits, radix) {
        visitor.visit_u128(v)
    } else {
        Err(de::Error::custom("integer number overflowed"))
    }
}

/// A float; `None` when a finite literal overflowed to infinity (`inf` itself is fine).
fn float_value(f: &DeFloat<'_>) -> Option<f64> {
    let v: f64 = f.as_str().parse().ok()?;
    (!v.is_infinite() || f.as_str().contains("inf")).then_some(v)
}

impl<'de> de::Deserializer<'de> for Node<'de> {
    type Error = Fault;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Fault> {
        match self.value {
            DeValue::String(std::borrow::Cow::Owned(s)) => visitor.visit_string(s),
            DeValue::String(std::borrow::Cow::Borrowed(s)) => visitor.visit_str(s),
            DeValue::Integer(i) => visit_integer(&i, visitor),
            DeValue::Float(f) => match float_value(&f) {
                Some(v) => visitor.visit_f64(v),
                None => Err(de::Error::custom("floating-point number overflowed")),
            },
            DeValue::Boolean(b) => visitor.visit_bool(b),
            DeValue::Datetime(d) => {
                visitor.visit_map(toml_datetime::de::DatetimeDeserializer::new(d))
            }
            DeValue::Array(items) => {
                visitor.visit_seq(SeqDeserializer::new(items.into_iter().map(Node::from)))
            }
            DeValue::Table(table) => visitor.visit_map(entries(table)),
        }
    }

    // `None` means an absent key; a present key is always `Some`.
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Fault> {
        visitor.visit_some(self)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, Fault> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        _fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Fault> {
        if serde_spanned::de::is_spanned(name) {
            let span = self.span.clone();
            return visitor.visit_map(serde_spanned::de::SpannedDeserializer::new(self, span));
        }
        match self.value {
            DeValue::Datetime(d) if toml_datetime::de::is_datetime(name) => {
                visitor.visit_map(toml_datetime::de::DatetimeDeserializer::new(d))
            }
            value => Node {
                value,
                span: self.span,
            }
            .deserialize_any(visitor),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Fault> {
        match self.value {
            DeValue::String(s) => visitor.visit_enum(s.into_deserializer()),
            DeValue::Table(table) => match table.len() {
                0 => Err(de::Error::custom(
                    "wanted exactly 1 element, found 0 elements",
                )),
                1 => visitor.visit_enum(MapAccessDeserializer::new(entries(table))),
                _ => Err(de::Error::custom(
                    "wanted exactly 1 element, more than 1 element",
                )),
            },
            _ => Err(de::Error::custom("wanted string or table")),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct seq tuple tuple_struct map identifier ignored_any
    }
}

/// The dotted key path (`plant.disturbance[0].bound`) of a serde path.
///
/// `toml::Spanned` and toml's datetimes are read as maps of private keys
/// (`$__serde_spanned_private_value`, `$__toml_private_datetime`); those are steps of
/// the wrappers, not keys of the file, and are left out.
pub(crate) fn dotted(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => out.push_str(&format!("[{index}]")),
            Segment::Map { key }
                if !key.starts_with("$__serde_spanned_private")
                    && !key.starts_with("$__toml_private") =>
            {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(key);
            }
            _ => {}
        }
    }
    out
}
