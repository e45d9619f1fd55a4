//! Editing a parsed scenario: a dotted field path (`plant.disturbance.0.bound`,
//! `model.initial_q[2]`), a number written at it, and the seeds of the random disturbances
//! offset per run.

/// One segment of a field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Parses a dotted field path (`plant.disturbance.0.bound`, `model.initial_q[2]`).
pub fn parse_field(field: &str) -> Result<Vec<Segment>, String> {
    let normalised = field.replace('[', ".").replace(']', "");
    let mut out = Vec::new();
    for part in normalised.split('.') {
        let part = part.trim();
        if part.is_empty() {
            return Err(format!("`{field}`: empty segment in the field path"));
        }
        if part.bytes().all(|b| b.is_ascii_digit()) {
            let i = part
                .parse()
                .map_err(|_| format!("`{field}`: index '{part}' is too large"))?;
            out.push(Segment::Index(i));
        } else {
            out.push(Segment::Key(part.to_owned()));
        }
    }
    if !matches!(out.first(), Some(Segment::Key(_))) {
        return Err(format!("`{field}`: must start with a key, e.g. `plant`"));
    }
    Ok(out)
}

/// Writes `value` at `field` in a parsed scenario; the error names the field and the fault.
pub fn set_field(root: &mut toml::Table, field: &str, value: f64) -> Result<(), String> {
    let path = parse_field(field)?;
    let Some((last, parents)) = path.split_last() else {
        return Err(format!("`{field}`: empty field path"));
    };
    let mut here = String::new();
    let mut table: Option<&mut toml::Table> = Some(root);
    let mut array: Option<&mut Vec<toml::Value>> = None;
    for seg in parents {
        let next = child((field, &here), seg, (table.take(), array.take()), |t, k| {
            t.get_mut(k)
                .ok_or_else(|| format!("`{field}`: the scenario has no `{}`", join(&here, k)))
        })?;
        here = match seg {
            Segment::Key(k) => join(&here, k),
            Segment::Index(i) => format!("{here}.{i}"),
        };
        match next {
            toml::Value::Table(t) => table = Some(t),
            toml::Value::Array(a) => array = Some(a),
            other => {
                return Err(format!(
                    "`{field}`: `{here}` is a {}, not a table or list",
                    other.type_str()
                ));
            }
        }
    }
    // The last key may be new: the number is written there.
    let slot = child((field, &here), last, (table, array), |t, k| {
        Ok(t.entry(k).or_insert(toml::Value::Float(value)))
    })?;
    match slot {
        toml::Value::Float(f) => *f = value,
        toml::Value::Integer(n) => {
            if value.fract() != 0.0 || value.abs() > 9.0e15 {
                return Err(format!(
                    "`{field}`: is a whole number in the scenario, {value} is not"
                ));
            }
            *n = value as i64;
        }
        toml::Value::Array(_) => {
            return Err(format!(
                "`{field}`: is a list; name one entry, e.g. `{field}.0`"
            ));
        }
        other => {
            return Err(format!(
                "`{field}`: is a {}, not a number",
                other.type_str()
            ));
        }
    }
    Ok(())
}

/// The value at `seg` below `here` (a table's key, or a list's index), for every segment
/// of a field path alike, so that a wrong kind of segment is one fault wherever it stands;
/// `key` finds a table's key (a parent must exist, the last segment may be new).
fn child<'a>(
    (field, here): (&str, &str),
    seg: &Segment,
    (table, array): (
        Option<&'a mut toml::Table>,
        Option<&'a mut Vec<toml::Value>>,
    ),
    key: impl FnOnce(&'a mut toml::Table, &str) -> Result<&'a mut toml::Value, String>,
) -> Result<&'a mut toml::Value, String> {
    match (seg, table, array) {
        (Segment::Key(k), Some(t), _) => key(t, k.as_str()),
        (Segment::Index(i), _, Some(a)) => {
            let len = a.len();
            a.get_mut(*i)
                .ok_or_else(|| format!("`{field}`: `{here}` has {len} entries, no index {i}"))
        }
        (Segment::Key(k), None, _) => Err(format!(
            "`{field}`: `{here}` is a list; use an index, not `{k}`"
        )),
        (Segment::Index(i), _, None) => {
            Err(format!("`{field}`: `{here}` is not a list; no index {i}"))
        }
    }
}

fn join(here: &str, key: &str) -> String {
    if here.is_empty() {
        key.to_owned()
    } else {
        format!("{here}.{key}")
    }
}

/// Adds `offset` to the `seed` of every `random` disturbance; returns how many there are.
pub fn offset_seeds(root: &mut toml::Table, offset: u64) -> Result<usize, String> {
    let Some(list) = root
        .get_mut("plant")
        .and_then(|p| p.get_mut("disturbance"))
        .and_then(toml::Value::as_array_mut)
    else {
        return Ok(0);
    };
    let mut n = 0;
    for (i, d) in list.iter_mut().enumerate() {
        if d.get("kind").and_then(toml::Value::as_str) != Some("random") {
            continue;
        }
        n += 1;
        if let Some(toml::Value::Integer(seed)) = d.get_mut("seed") {
            let off = i64::try_from(offset).map_err(|_| "seed offset too large".to_owned())?;
            *seed = seed
                .checked_add(off)
                .ok_or_else(|| format!("`plant.disturbance.{i}.seed` + {offset} overflows"))?;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> toml::Table {
        toml::from_str(
            r#"
            [model]
            initial_q = [0.1, 0.2]
            name = "x"
            [controller]
            horizon = 2
            [[plant.disturbance]]
            kind = "random"
            seed = 4
            bound = 1.0
            [[plant.disturbance]]
            kind = "pulse"
            bound = 2.0
            "#,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn sets_nested_fields_and_names_faults() {
        let mut d = doc();
        set_field(&mut d, "plant.disturbance.1.bound", 3.5).unwrap_or_else(|e| panic!("{e}"));
        set_field(&mut d, "model.initial_q[1]", -0.5).unwrap_or_else(|e| panic!("{e}"));
        set_field(&mut d, "controller.horizon", 7.0).unwrap_or_else(|e| panic!("{e}"));
        set_field(&mut d, "plant.mass_scale", 1.2).unwrap_or_else(|e| panic!("{e}"));
        let text = toml::to_string(&d).unwrap_or_else(|e| panic!("{e}"));
        let back: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            back["plant"]["disturbance"][1]["bound"].as_float(),
            Some(3.5)
        );
        assert_eq!(back["model"]["initial_q"][1].as_float(), Some(-0.5));
        assert_eq!(back["controller"]["horizon"].as_integer(), Some(7));
        assert_eq!(back["plant"]["mass_scale"].as_float(), Some(1.2));

        let err = |f: &str, v: f64| set_field(&mut doc(), f, v).expect_err(f);
        assert!(err("plant.disturbance.5.bound", 1.0).contains("has 2 entries, no index 5"));
        assert!(err("nothing.x", 1.0).contains("the scenario has no `nothing`"));
        assert!(err("model.initial_q", 1.0).contains("is a list; name one entry"));
        assert!(err("model.name", 1.0).contains("is a string, not a number"));
        assert!(err("controller.horizon", 2.5).contains("whole number"));
        assert!(err("plant.disturbance.x", 1.0).contains("is a list; use an index"));
        assert!(err("0.a", 1.0).contains("must start with a key"));
        assert!(err("model..a", 1.0).contains("empty segment"));
    }

    #[test]
    fn seeds_offset_only_random_disturbances() {
        let mut d = doc();
        assert_eq!(offset_seeds(&mut d, 3), Ok(1));
        assert_eq!(d["plant"]["disturbance"][0]["seed"].as_integer(), Some(7));
        assert!(d["plant"]["disturbance"][1].get("seed").is_none());
    }
}
