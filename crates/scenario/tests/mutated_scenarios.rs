//! Property test: mutated scenario text never panics the loader, and every
//! error it returns points inside the file.

use std::path::{Path, PathBuf};

use feasible_scenario::load_str;
use proptest::prelude::*;

fn scenario_paths() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut paths = vec![root.join("planar2-reach.toml")];
    for name in [
        "example1-classical-optimal",
        "example1-classical-suboptimal",
        "example1-dual-optimal",
        "example1-dual-suboptimal",
        "example2-disturbance",
        "example2-mismatch",
    ] {
        paths.push(root.join("paper").join(format!("{name}.toml")));
    }
    paths
}

/// Fragments that stress the parser and the validator.
const FRAGMENTS: &[&str] = &[
    "",
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    ",",
    ".",
    "\"",
    "'",
    "#",
    "\n",
    " ",
    "é",
    "\u{0}",
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1.5",
    "99999999999999999999",
    "[]",
    "[[]]",
    "[1, 2, 3]",
    "{}",
    "{ min = 3, max = 1 }",
    "true",
    "\"x\"",
    "kind",
    "mu",
    "A",
    "Q",
    "horizon",
    "[model]",
    "[plant]",
    "[[plant.disturbance]]",
    "kind = \"pulse\"",
    "x0 = 3",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace `len` bytes at `at` (a fraction of the text length) by a fragment.
    Replace {
        at: f64,
        len: usize,
        fragment: usize,
    },
    /// Delete a whole line.
    DeleteLine { at: f64 },
    /// Duplicate a whole line.
    DuplicateLine { at: f64 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0.0..1.0f64, 0usize..8, 0..FRAGMENTS.len())
            .prop_map(|(at, len, fragment)| Mutation::Replace { at, len, fragment }),
        (0.0..1.0f64).prop_map(|at| Mutation::DeleteLine { at }),
        (0.0..1.0f64).prop_map(|at| Mutation::DuplicateLine { at }),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let pos = |at: f64, len: usize| ((at * len as f64) as usize).min(len);
    match m {
        Mutation::Replace { at, len, fragment } => {
            let mut start = pos(*at, text.len());
            while !text.is_char_boundary(start) {
                start -= 1;
            }
            let mut end = (start + len).min(text.len());
            while !text.is_char_boundary(end) {
                end += 1;
            }
            format!("{}{}{}", &text[..start], FRAGMENTS[*fragment], &text[end..])
        }
        Mutation::DeleteLine { at } | Mutation::DuplicateLine { at } => {
            let mut lines: Vec<&str> = text.lines().collect();
            let i = pos(*at, lines.len().saturating_sub(1));
            if matches!(m, Mutation::DeleteLine { .. }) {
                lines.remove(i);
            } else {
                let l = lines[i];
                lines.insert(i, l);
            }
            lines.join("\n")
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_never_panic(
        file in 0..7usize,
        mutations in proptest::collection::vec(mutation(), 1..4),
    ) {
        let path = &scenario_paths()[file];
        let original = std::fs::read_to_string(path).unwrap_or_default();
        prop_assume!(!original.is_empty());
        let mut text = original;
        for m in &mutations {
            text = apply(&text, m);
        }
        if let Err(e) = load_str(&text, path) {
            let lines = text.lines().count() + 1;
            for single in e.errors() {
                if let Some(at) = single.location() {
                    prop_assert!(at.line >= 1 && at.line <= lines, "{single} (file has {lines} lines)");
                    prop_assert!(at.column >= 1);
                }
                let msg = single.to_string();
                prop_assert!(msg.contains(&path.display().to_string()), "{msg}");
            }
        }
    }
}
