//! Small argument parsers shared by the subcommands (clap value parsers).

/// Parses `NAME=VALUE` (a locked joint and its position).
pub fn name_value(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("expected NAME=VALUE, got '{s}'"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("empty joint name in '{s}'"));
    }
    let value = parse_finite(value.trim()).map_err(|e| format!("joint '{name}': {e}"))?;
    Ok((name.to_owned(), value))
}

/// A comma-separated list of finite numbers, as one argument value.
///
/// A newtype so that clap stores the whole list as one value (an `Option<Vec<f64>>`
/// field would make clap expect one `f64` per occurrence).
#[derive(Debug, Clone, PartialEq)]
pub struct NumberList(pub Vec<f64>);

/// Parses a comma-separated list of finite numbers, e.g. `0.1,-0.2,0`.
pub fn number_list(s: &str) -> Result<NumberList, String> {
    s.split(',')
        .enumerate()
        .map(|(i, item)| parse_finite(item.trim()).map_err(|e| format!("entry {}: {e}", i + 1)))
        .collect::<Result<Vec<f64>, String>>()
        .map(NumberList)
}

/// Parses the command line; on an error prints it as one line on stderr and exits
/// with code 2 (help and version requests print as usual and exit 0).
pub fn parse_or_exit<P: clap::Parser>(program: &str) -> P {
    match P::try_parse() {
        Ok(parsed) => parsed,
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            std::process::exit(0);
        }
        Err(e) => {
            eprintln!("{program}: {} (see --help)", one_line(&e));
            std::process::exit(i32::from(crate::exit::BAD_INPUT));
        }
    }
}

/// A clap error as one line: its first paragraph (the message and, for missing
/// arguments, the indented list of them), without the usage and help hints.
fn one_line(e: &clap::Error) -> String {
    if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        return "a subcommand is required".to_owned();
    }
    let text = e.render().to_string();
    let paragraph: Vec<&str> = text
        .lines()
        .skip_while(|l| l.trim().is_empty())
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    if paragraph.is_empty() {
        return "invalid arguments".to_owned();
    }
    paragraph.join(" ").trim_start_matches("error: ").to_owned()
}

/// Parses a strictly positive, finite number (a sample time).
pub fn positive(s: &str) -> Result<f64, String> {
    let v = parse_finite(s.trim())?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be > 0, got {v}"))
    }
}

/// `--sweep FIELD=START:STOP:COUNT`: `COUNT` equally spaced values of one scenario field.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Dotted path of the field in the scenario TOML (`plant.disturbance.0.bound`).
    pub field: String,
    /// First value.
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Number of values (`>= 1`; with 1 only `START` is run).
    pub count: usize,
}

impl Sweep {
    /// The swept values, `START` to `STOP` inclusive, equally spaced.
    pub fn values(&self) -> Vec<f64> {
        if self.count <= 1 {
            return vec![self.start];
        }
        let step = (self.stop - self.start) / (self.count - 1) as f64;
        (0..self.count)
            .map(|i| {
                if i + 1 == self.count {
                    self.stop
                } else {
                    self.start + step * i as f64
                }
            })
            .collect()
    }
}

/// Parses `FIELD=START:STOP:COUNT` (finite numbers, `COUNT` a whole number in 1..=10000).
pub fn sweep(s: &str) -> Result<Sweep, String> {
    let (field, range) = s
        .split_once('=')
        .ok_or_else(|| format!("expected FIELD=START:STOP:COUNT, got '{s}'"))?;
    let field = field.trim();
    if field.is_empty() {
        return Err(format!("empty FIELD in '{s}'"));
    }
    let parts: Vec<&str> = range.split(':').map(str::trim).collect();
    let [start, stop, count] = parts.as_slice() else {
        return Err(format!(
            "'{field}': expected START:STOP:COUNT after '=', got '{range}'"
        ));
    };
    let start = parse_finite(start).map_err(|e| format!("'{field}': START: {e}"))?;
    let stop = parse_finite(stop).map_err(|e| format!("'{field}': STOP: {e}"))?;
    let count: usize = count
        .parse()
        .ok()
        .filter(|c| (1..=10_000).contains(c))
        .ok_or_else(|| {
            format!("'{field}': COUNT must be a whole number in 1..=10000, got '{count}'")
        })?;
    Ok(Sweep {
        field: field.to_owned(),
        start,
        stop,
        count,
    })
}

/// Parses `FIELD=VALUE` (a scenario field and a finite number).
pub fn field_value(s: &str) -> Result<(String, f64), String> {
    let (field, value) = s
        .split_once('=')
        .ok_or_else(|| format!("expected FIELD=VALUE, got '{s}'"))?;
    let field = field.trim();
    if field.is_empty() {
        return Err(format!("empty FIELD in '{s}'"));
    }
    let value = parse_finite(value.trim()).map_err(|e| format!("'{field}': {e}"))?;
    Ok((field.to_owned(), value))
}

fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("'{s}' is not finite"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_name_value_and_rejects_faults() {
        assert_eq!(name_value("finger=0.02"), Ok(("finger".to_owned(), 0.02)));
        assert!(name_value("finger").is_err());
        assert!(name_value("=1").is_err());
        assert!(name_value("f=nan").is_err());
    }

    #[test]
    fn parses_lists() {
        assert_eq!(
            number_list("1, -2.5,0"),
            Ok(NumberList(vec![1.0, -2.5, 0.0]))
        );
        assert!(number_list("1,,2").is_err());
        assert!(number_list("1,inf").is_err());
        assert_eq!(positive("0.01"), Ok(0.01));
        assert!(positive("0").is_err());
    }

    #[test]
    fn parses_sweeps_with_both_ends_exact() {
        let Ok(sw) = sweep("plant.disturbance.0.bound=0:1:5") else {
            panic!("valid sweep")
        };
        assert_eq!(sw.field, "plant.disturbance.0.bound");
        assert_eq!(sw.values(), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        // 0.1 * 3 is not 0.3 in floating point: the last value is STOP itself.
        let Ok(sw) = sweep("x=0:0.3:4") else {
            panic!("valid sweep")
        };
        assert_eq!(sw.values().last(), Some(&0.3));
        assert_eq!(sweep("x=2:9:1").map(|s| s.values()), Ok(vec![2.0]));
        for bad in [
            "x",
            "=0:1:2",
            "x=0:1",
            "x=0:1:0",
            "x=0:1:2.5",
            "x=a:1:2",
            "x=0:inf:2",
        ] {
            assert!(sweep(bad).is_err(), "{bad}");
        }
        assert_eq!(field_value("a.b=3"), Ok(("a.b".to_owned(), 3.0)));
        assert!(field_value("a.b").is_err());
    }
}
