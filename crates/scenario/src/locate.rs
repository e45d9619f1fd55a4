//! Turning byte offsets of a TOML document into `line:column` and dotted key paths.
//!
//! toml reports errors with a byte span; a person wants `file:line:col` and the
//! field (`controller.mu`). The key path is found by walking the spanned document
//! tree (`toml::de::DeTable`) for the deepest key or value containing the offset.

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

/// A parsed, spanned view of the document used to name the field at an offset.
pub(crate) struct Locator<'i> {
    root: Option<DeTable<'i>>,
}

impl<'i> Locator<'i> {
    /// Parse `src` for locating; a document that does not parse locates nothing.
    pub(crate) fn new(src: &'i str) -> Self {
        let root = DeTable::parse(src).ok().map(|t| t.into_inner());
        Self { root }
    }

    /// Dotted key path (`model.A[1]`) of the deepest key or value containing `offset`.
    ///
    /// Returns an empty string when the offset lies outside every key and value
    /// (for instance at the top of the file).
    pub(crate) fn path_at(&self, offset: usize) -> String {
        let mut path = String::new();
        if let Some(root) = &self.root {
            walk_table(root, offset, &mut path);
        }
        path
    }

    /// Byte span of the key at a dotted path (`controller.terminal.kind`,
    /// `plant.disturbance[0].bound`); for a path ending in an index, the item's span.
    pub(crate) fn span_of(&self, dotted: &str) -> Option<Range<usize>> {
        let mut table = self.root.as_ref()?;
        let mut segments = dotted.split('.').peekable();
        while let Some(segment) = segments.next() {
            let (key, indices) = split_indices(segment)?;
            let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == key)?;
            let last = segments.peek().is_none();
            if last && indices.is_empty() {
                return Some(k.span());
            }
            let mut value = v;
            for i in indices {
                value = match value.get_ref() {
                    DeValue::Array(items) => items.get(i)?,
                    _ => return None,
                };
            }
            if last {
                return Some(value.span());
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

fn contains(span: &Range<usize>, offset: usize) -> bool {
    span.start <= offset && offset < span.end.max(span.start + 1)
}

fn push_key(path: &mut String, key: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(key);
}

fn walk_table(table: &DeTable<'_>, offset: usize, path: &mut String) -> bool {
    for (key, value) in table.iter() {
        if contains(&key.span(), offset) {
            push_key(path, key.get_ref());
            return true;
        }
        if contains(&value.span(), offset) {
            push_key(path, key.get_ref());
            walk_value(value.get_ref(), offset, path);
            return true;
        }
    }
    // Standard tables (`[controller]`) have spans that need not cover their
    // keys; descend into every table value and keep the first hit.
    for (key, value) in table.iter() {
        if let DeValue::Table(inner) = value.get_ref() {
            let mut sub = path.clone();
            push_key(&mut sub, key.get_ref());
            if walk_table(inner, offset, &mut sub) {
                *path = sub;
                return true;
            }
        }
        if let DeValue::Array(items) = value.get_ref() {
            // Arrays of tables (`[[plant.disturbance]]`).
            for (i, item) in items.iter().enumerate() {
                if let DeValue::Table(inner) = item.get_ref() {
                    let mut sub = path.clone();
                    push_key(&mut sub, key.get_ref());
                    sub.push_str(&format!("[{i}]"));
                    if contains(&item.span(), offset) || walk_table(inner, offset, &mut sub) {
                        *path = sub;
                        return true;
                    }
                }
            }
        }
    }
    false
}

fn walk_value(value: &DeValue<'_>, offset: usize, path: &mut String) {
    match value {
        DeValue::Table(t) => {
            walk_table(t, offset, path);
        }
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                if contains(&item.span(), offset) {
                    path.push_str(&format!("[{i}]"));
                    walk_value(item.get_ref(), offset, path);
                    return;
                }
            }
        }
        _ => {}
    }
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
    fn path_at_finds_nested_keys_and_array_items() {
        let src = "name = \"x\"\n[model]\nkind = \"linear\"\nA = [[1.0, 2.0], [3.0, 4.0]]\n";
        let loc = Locator::new(src);
        let offset_kind = src.find("kind").unwrap_or(0);
        assert_eq!(loc.path_at(offset_kind), "model.kind");
        let offset_three = src.find("3.0").unwrap_or(0);
        assert_eq!(loc.path_at(offset_three), "model.A[1][0]");
        assert_eq!(loc.path_at(1), "name");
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
