//! A small element tree read with quick-xml, kept beside urdf-rs's typed parse.
//!
//! urdf-rs silently defaults what a URDF leaves out (a missing `<limit>` becomes
//! zeros, a missing `<inertial>` a zero mass) and drops unparsable vector
//! components; this tree lets the loader see what the file actually says, with
//! line numbers for the error messages.

use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

use crate::error::UrdfErrorKind;

/// Deepest element nesting accepted (a URDF nests about five levels).
pub(crate) const MAX_DEPTH: usize = 64;

/// One XML element: tag, attributes in document order, children, 1-based line.
#[derive(Debug, Clone)]
pub(crate) struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    pub line: usize,
}

impl Element {
    /// The value of an attribute, if present.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Children with a given tag.
    pub fn children_named<'a>(&'a self, tag: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == tag)
    }

    /// The first child with a given tag.
    pub fn child(&self, tag: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == tag)
    }
}

/// Counts lines incrementally as the reader advances.
struct LineCounter<'a> {
    text: &'a [u8],
    pos: usize,
    line: usize,
}

impl LineCounter<'_> {
    fn line_at(&mut self, pos: usize) -> usize {
        let pos = pos.min(self.text.len());
        if pos >= self.pos {
            if let Some(slice) = self.text.get(self.pos..pos) {
                self.line += slice.iter().filter(|&&b| b == b'\n').count();
            }
        } else {
            // Rewinding (error positions): count from the start.
            self.line = 1 + self
                .text
                .get(..pos)
                .map_or(0, |s| s.iter().filter(|&&b| b == b'\n').count());
        }
        self.pos = pos;
        self.line
    }
}

fn element_from(start: &BytesStart<'_>, line: usize) -> Result<Element, UrdfErrorKind> {
    let name = String::from_utf8_lossy(start.name().as_ref()).into_owned();
    let mut attrs = Vec::new();
    for attr in start.attributes() {
        let attr = attr.map_err(|e| UrdfErrorKind::Xml {
            message: format!("<{name}>: {e}"),
        })?;
        let key = String::from_utf8_lossy(attr.key.as_ref()).into_owned();
        let value = attr
            .unescape_value()
            .map_err(|e| UrdfErrorKind::Xml {
                message: format!("<{name}> attribute '{key}': {e}"),
            })?
            .into_owned();
        if attrs.iter().any(|(k, _)| *k == key) {
            return Err(UrdfErrorKind::Xml {
                message: format!("<{name}>: attribute '{key}' appears twice"),
            });
        }
        attrs.push((key, value));
    }
    Ok(Element {
        name,
        attrs,
        children: Vec::new(),
        line,
    })
}

/// Parses `text` into its single root element. Errors carry the 1-based line.
pub(crate) fn parse(text: &str) -> Result<Element, (Option<usize>, UrdfErrorKind)> {
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut lines = LineCounter {
        text: text.as_bytes(),
        pos: 0,
        line: 1,
    };
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let before = usize::try_from(reader.buffer_position()).unwrap_or(usize::MAX);
        let event = match reader.read_event() {
            Ok(e) => e,
            Err(e) => {
                let pos = usize::try_from(reader.error_position()).unwrap_or(usize::MAX);
                let line = lines.line_at(pos);
                return Err((
                    Some(line),
                    UrdfErrorKind::Xml {
                        message: e.to_string(),
                    },
                ));
            }
        };
        // Element starts: the '<' is after any whitespace skipped since `before`.
        let line = {
            let skip = text
                .as_bytes()
                .get(before..)
                .and_then(|s| s.iter().position(|&b| b == b'<'))
                .unwrap_or(0);
            lines.line_at(before.saturating_add(skip))
        };
        match event {
            Event::Start(start) => {
                if stack.len() >= MAX_DEPTH {
                    return Err((Some(line), UrdfErrorKind::TooDeep { limit: MAX_DEPTH }));
                }
                let el = element_from(&start, line).map_err(|k| (Some(line), k))?;
                stack.push(el);
            }
            Event::Empty(start) => {
                let el = element_from(&start, line).map_err(|k| (Some(line), k))?;
                attach(&mut stack, &mut root, el, line)?;
            }
            Event::End(_) => {
                // check_end_names guarantees the tag matches the open element.
                let Some(el) = stack.pop() else {
                    return Err((
                        Some(line),
                        UrdfErrorKind::Xml {
                            message: "closing tag without an opening tag".into(),
                        },
                    ));
                };
                attach(&mut stack, &mut root, el, line)?;
            }
            Event::Text(t) if stack.is_empty() && t.iter().any(|b| !b.is_ascii_whitespace()) => {
                return Err((
                    Some(line),
                    UrdfErrorKind::Xml {
                        message: "text outside the root element".into(),
                    },
                ));
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err((
            Some(open.line),
            UrdfErrorKind::Xml {
                message: format!("<{}> is never closed", open.name),
            },
        ));
    }
    root.ok_or((
        None,
        UrdfErrorKind::Xml {
            message: "the document has no root element".into(),
        },
    ))
}

fn attach(
    stack: &mut [Element],
    root: &mut Option<Element>,
    el: Element,
    line: usize,
) -> Result<(), (Option<usize>, UrdfErrorKind)> {
    if let Some(parent) = stack.last_mut() {
        parent.children.push(el);
        Ok(())
    } else if root.is_some() {
        Err((
            Some(line),
            UrdfErrorKind::Xml {
                message: format!("a second root element <{}>", el.name),
            },
        ))
    } else {
        *root = Some(el);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_attributes() {
        let text =
            "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\">\n  </link>\n</robot>\n";
        let root = parse(text).expect("well-formed");
        assert_eq!(root.name, "robot");
        assert_eq!(root.line, 1);
        assert_eq!(root.children.len(), 2);
        assert_eq!(root.children[0].line, 2);
        assert_eq!(root.children[1].line, 3);
        assert_eq!(root.children[1].attr("name"), Some("b"));
    }

    #[test]
    fn unclosed_and_mismatched() {
        assert!(matches!(
            parse("<robot><link name=\"a\">"),
            Err((_, UrdfErrorKind::Xml { .. }))
        ));
        assert!(matches!(
            parse("<robot>\n<link></joint></robot>"),
            Err((Some(2), UrdfErrorKind::Xml { .. }))
        ));
    }
}
