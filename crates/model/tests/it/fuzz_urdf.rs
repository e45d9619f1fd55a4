//! Mutated URDF text never panics the loader (nor the dynamics of whatever
//! still loads): proptest applies random edits to real files.

use crate::common::path;
use feasible_model::{DynamicsWorkspace, Robot};
use proptest::prelude::*;

const SOURCES: [&str; 3] = [
    "../../robots/arm7.urdf",
    "tests/urdf/panda_like.urdf",
    "tests/urdf/mobile_like.urdf",
];

const TOKENS: [&str; 14] = [
    "nan", "-1", "0", "1e308", "", "1 2", "-0", "inf", "<", "\"", "/>", "&amp;", "0 0 0",
    "revolute",
];

#[derive(Debug, Clone)]
enum Edit {
    Delete { at: usize, len: usize },
    Duplicate { at: usize, len: usize },
    Insert { at: usize, token: usize },
    ReplaceNumber { nth: usize, token: usize },
    Truncate { at: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(at, len)| Edit::Delete { at, len }),
        (any::<usize>(), 1usize..200).prop_map(|(at, len)| Edit::Duplicate { at, len }),
        (any::<usize>(), 0usize..TOKENS.len()).prop_map(|(at, token)| Edit::Insert { at, token }),
        (any::<usize>(), 0usize..TOKENS.len())
            .prop_map(|(nth, token)| Edit::ReplaceNumber { nth, token }),
        any::<usize>().prop_map(|at| Edit::Truncate { at }),
    ]
}

/// Nearest char boundary at or below `i`.
fn floor(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(mut s: String, e: &Edit) -> String {
    let n = s.len().max(1);
    match *e {
        Edit::Delete { at, len } => {
            let a = floor(&s, at % n);
            let b = floor(&s, a + len);
            s.replace_range(a..b, "");
        }
        Edit::Duplicate { at, len } => {
            let a = floor(&s, at % n);
            let b = floor(&s, a + len);
            let piece = s[a..b].to_owned();
            s.insert_str(b, &piece);
        }
        Edit::Insert { at, token } => {
            let a = floor(&s, at % n);
            s.insert_str(a, TOKENS[token]);
        }
        Edit::ReplaceNumber { nth, token } => {
            let starts: Vec<usize> = s
                .char_indices()
                .filter(|&(i, c)| {
                    c.is_ascii_digit() && (i == 0 || !s.as_bytes()[i - 1].is_ascii_digit())
                })
                .map(|(i, _)| i)
                .collect();
            if !starts.is_empty() {
                let a = starts[nth % starts.len()];
                let b = a + s[a..]
                    .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                    .unwrap_or(s.len() - a);
                s.replace_range(a..b, TOKENS[token]);
            }
        }
        Edit::Truncate { at } => {
            let a = floor(&s, at % n);
            s.truncate(a);
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdf_never_panics(which in 0usize..SOURCES.len(), edits in proptest::collection::vec(edit(), 1..4)) {
        let mut text = std::fs::read_to_string(path(SOURCES[which])).expect("source");
        for e in &edits {
            text = apply(text, e);
        }
        if let Ok(robot) = Robot::from_urdf_str(&text) {
            let params = robot.nominal_parameters();
            let mut ws = DynamicsWorkspace::new(&robot);
            let n = robot.dof();
            let q = vec![0.1; n];
            let mut out = vec![0.0; n];
            // Ok or Err are both fine; a panic is not.
            let _ = robot.forward_dynamics(&params, &q, &q, &q, &mut ws, &mut out);
            let _ = robot.linearize(&params, &q, 0.01);
        }
    }
}
