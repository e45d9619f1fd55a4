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
}
