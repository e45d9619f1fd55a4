//! Turning byte offsets of a TOML document into `line:column`, and key paths into spans.
//!
//! A person wants `file:line:col` for a field (`controller.mu`); the spanned document
//! tree (`toml::de::DeTable`) gives the byte span of the key or value at a key path.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// 1-based line and column (in characters) of byte `offset` in `src`.
///
/// Offsets past the end map to the position just after the last character;
/// offsets inside a multi-byte character map to that character.
pub(crate) fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(src.len());
    while offset > 0 && !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = src.get(..offset).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before.get(line_start..).map_or(0, |s| s.chars().count()) + 1;
    (line, column)
}

/// A parsed, spanned view of the document, to find where a field is written.
pub(crate) struct Locator<'i> {
    root: Option<DeTable<'i>>,
}

impl<'i> Locator<'i> {
    /// Parse `src` for locating; a document that does not parse locates nothing.
    pub(crate) fn new(src: &'i str) -> Self {
        let root = DeTable::parse(src).ok().map(|t| t.into_inner());
        Self { root }
    }

    /// Byte span of the key at a dotted path (`controller.terminal.kind`,
    /// `plant.disturbance[0].bound`); for a path ending in an index, the item's span.
    pub(crate) fn span_of(&self, dotted: &str) -> Option<Range<usize>> {
        self.entry(dotted).map(|(key, value)| key.unwrap_or(value))
    }

    /// Byte span of the value at a dotted path (for a `[table]`, its header).
    pub(crate) fn value_span_of(&self, dotted: &str) -> Option<Range<usize>> {
        self.entry(dotted).map(|(_, value)| value)
    }

    /// The one key of the table at a dotted path, if it is a table of one entry.
    pub(crate) fn sole_key(&self, dotted: &str) -> Option<String> {
        let mut table = self.root.as_ref()?;
        let mut segments = dotted.split('.').peekable();
        while let Some(segment) = segments.next() {
            let (key, indices) = split_indices(segment)?;
            let (_, mut value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == key)?;
            for &i in &indices {
                value = match value.get_ref() {
                    DeValue::Array(items) => items.get(i)?,
                    _ => return None,
                };
            }
            table = match value.get_ref() {
                DeValue::Table(t) => t,
                _ => return None,
            };
            if segments.peek().is_none() {
                let mut keys = table.keys();
                return match (keys.next(), keys.next()) {
                    (Some(only), None) => Some(only.get_ref().to_string()),
                    _ => None,
                };
            }
        }
        None
    }

    /// The key's span (none for a path ending in an index) and the value's span.
    fn entry(&self, dotted: &str) -> Option<(Option<Range<usize>>, Range<usize>)> {
        let mut table = self.root.as_ref()?;
        let mut segments = dotted.split('.').peekable();
        while let Some(segment) = segments.next() {
            let (key, indices) = split_indices(segment)?;
            let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == key)?;
            let last = segments.peek().is_none();
            let mut value = v;
            for &i in &indices {
                value = match value.get_ref() {
                    DeValue::Array(items) => items.get(i)?,
                    _ => return None,
                };
            }
            if last {
                let key_span = indices.is_empty().then(|| k.span());
                return Some((key_span, value.span()));
            }
            table = match value.get_ref() {
                DeValue::Table(t) => t,
                _ => return None,
            };
        }
        None
    }
}

/// `"disturbance[0][1]"` -> `("disturbance", [0, 1])`.
fn split_indices(segment: &str) -> Option<(&str, Vec<usize>)> {
    let (key, mut rest) = match segment.find('[') {
        Some(i) => (segment.get(..i)?, segment.get(i..)?),
        None => return Some((segment, Vec::new())),
    };
    let mut indices = Vec::new();
    while let Some(inner) = rest.strip_prefix('[') {
        let close = inner.find(']')?;
        indices.push(inner.get(..close)?.parse().ok()?);
        rest = inner.get(close + 1..)?;
    }
    rest.is_empty().then_some((key, indices))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_lines_and_characters() {
        let src = "a = 1\nbé = 2\n";
        assert_eq!(line_col(src, 0), (1, 1));
        assert_eq!(line_col(src, 6), (2, 1));
        // 'é' is two bytes; the '=' after "bé " is the 4th character.
        assert_eq!(line_col(src, 10), (2, 4));
        // inside the multi-byte character and past the end do not panic
        assert_eq!(line_col(src, 8), (2, 2));
        assert_eq!(line_col(src, 1000), (3, 1));
    }

    #[test]
    fn value_span_of_finds_values_and_table_headers() {
        let src = "name = \"x\"\n[model]\nkind = \"linear\"\nA = [[1.0, 2.0], [3.0, 4.0]]\n";
        let loc = Locator::new(src);
        let span = loc.value_span_of("model.A[1][0]");
        assert_eq!(span.map(|s| s.start), src.find("3.0"));
        let span = loc.value_span_of("model.kind");
        assert_eq!(span.map(|s| s.start), src.find("\"linear"));
        assert!(loc.value_span_of("model.A[2]").is_none());
        assert!(loc.value_span_of("").is_none());
    }

    #[test]
    fn span_of_finds_table_keys() {
        let src = "[controller]\nmu = 0.5\n[controller.terminal]\nkind = \"box\"\n";
        let loc = Locator::new(src);
        let span = loc.span_of("controller.terminal.kind");
        assert_eq!(span.map(|s| s.start), src.rfind("kind"));
        let src = "[plant]\nkind = \"x\"\n[[plant.disturbance]]\nbound = 1\n[[plant.disturbance]]\nkind = \"pulse\"\nbound = 2\n";
        let loc = Locator::new(src);
        let span = loc.span_of("plant.disturbance[1].bound");
        assert_eq!(span.map(|s| s.start), src.rfind("bound"));
        assert!(loc.span_of("plant.disturbance[2].bound").is_none());
        assert!(loc.span_of("plant.disturbance[x]").is_none());
    }
}
