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
    use clap::error::ErrorKind;
    match P::try_parse() {
        Ok(parsed) => parsed,
        Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {
            let _ = e.print();
            std::process::exit(0);
        }
        Err(e) => {
            eprintln!("{program}: {} (see --help)", one_line(&e));
            std::process::exit(i32::from(crate::exit::BAD_INPUT));
        }
    }
}

/// A clap error as one line, built from its kind and the context clap attaches (the
/// argument, the value, the accepted values, the validator's message): clap's rendered
/// text is laid out for a terminal, with usage and tips, and is not parsed back.
fn one_line(e: &clap::Error) -> String {
    use clap::error::{ContextKind, ErrorKind};
    let get = |kind| e.get(kind).map(ToString::to_string).unwrap_or_default();
    let arg = get(ContextKind::InvalidArg);
    let value = get(ContextKind::InvalidValue);
    let mut line = match e.kind() {
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand | ErrorKind::MissingSubcommand => {
            return "a subcommand is required".to_owned();
        }
        ErrorKind::UnknownArgument => format!("unexpected argument '{arg}' found"),
        ErrorKind::InvalidSubcommand => format!(
            "unrecognized subcommand '{}'",
            get(ContextKind::InvalidSubcommand)
        ),
        ErrorKind::InvalidValue if value.is_empty() => {
            format!("a value is required for '{arg}' but none was supplied")
        }
        ErrorKind::InvalidValue => format!("invalid value '{value}' for '{arg}'"),
        ErrorKind::ValueValidation => {
            let why = std::error::Error::source(e).map_or_else(String::new, |s| format!(": {s}"));
            format!("invalid value '{value}' for '{arg}'{why}")
        }
        ErrorKind::MissingRequiredArgument => {
            format!("the following required arguments were not provided: {arg}")
        }
        ErrorKind::ArgumentConflict => format!(
            "the argument '{arg}' cannot be used with '{}'",
            get(ContextKind::PriorArg)
        ),
        ErrorKind::NoEquals => format!("equal sign is needed when assigning values to '{arg}'"),
        ErrorKind::TooManyValues => format!("unexpected value '{value}' for '{arg}' found"),
        ErrorKind::TooFewValues | ErrorKind::WrongNumberOfValues => {
            format!("wrong number of values for '{arg}'")
        }
        // The kind's own description ("invalid UTF-8 was detected in one or more
        // arguments", ...), with the argument when clap names one.
        kind => {
            let what = kind.as_str().unwrap_or("invalid arguments").to_owned();
            if arg.is_empty() {
                what
            } else {
                format!("{what}: '{arg}'")
            }
        }
    };
    for (hint, kind) in [
        ("possible values", ContextKind::ValidValue),
        ("did you mean", ContextKind::SuggestedValue),
        ("did you mean", ContextKind::SuggestedArg),
        ("did you mean", ContextKind::SuggestedSubcommand),
    ] {
        let text = get(kind);
        if !text.is_empty() {
            line.push_str(&format!(" ({hint}: {text})"));
        }
    }
    line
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

/// `--shard`: which share of a campaign's runs this process runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardArg {
    /// `I/N`: share `I` (from 0) of `N`.
    Fixed(Shard),
    /// `auto`: from a Slurm job array or a Kubernetes Indexed Job (see [`Shard::from_env`]).
    Auto,
}

/// Share `index` of `count` disjoint shares of a campaign (`index < count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which share, counted from 0 (as Slurm array and Kubernetes completion indices are).
    pub index: u64,
    /// How many shares.
    pub count: u64,
}

impl Shard {
    /// The whole campaign: share 0 of 1.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// The shard of a Slurm job array task (`SLURM_ARRAY_TASK_ID` less
    /// `SLURM_ARRAY_TASK_MIN`, of `SLURM_ARRAY_TASK_COUNT`) or of a Kubernetes Indexed Job
    /// pod (`JOB_COMPLETION_INDEX`, of `FEASIBLE_SHARD_COUNT`: the Job API does not give a
    /// pod its `completions`, so the manifest sets it beside). `var` reads a variable.
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        let num = |name: &str| -> Result<Option<u64>, String> {
            match var(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("--shard auto: {name}='{v}' is not a whole number")),
            }
        };
        let (index, count, from) = if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(
                "--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not",
            )?;
            if let Some(step) = num("SLURM_ARRAY_TASK_STEP")?
                && step != 1
            {
                return Err(format!(
                    "--shard auto: the job array steps by {step}; give it consecutive \
                     indices (e.g. --array=0-{})",
                    count.saturating_sub(1)
                ));
            }
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| {
                format!(
                    "--shard auto: SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"
                )
            })?;
            (index, count, "SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT")
        } else if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("FEASIBLE_SHARD_COUNT")?.ok_or(
                "--shard auto: JOB_COMPLETION_INDEX is set but FEASIBLE_SHARD_COUNT (the \
                 Job's completions) is not",
            )?;
            (index, count, "JOB_COMPLETION_INDEX/FEASIBLE_SHARD_COUNT")
        } else {
            return Err(
                "--shard auto: neither SLURM_ARRAY_TASK_ID (a Slurm job array) nor \
                        JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) is set"
                    .to_owned(),
            );
        };
        Shard::new(index, count).map_err(|e| format!("--shard auto ({from}): {e}"))
    }

    /// Checks `index < count` and `count >= 1`.
    pub fn new(index: u64, count: u64) -> Result<Shard, String> {
        if count == 0 {
            return Err("the number of shards N must be at least 1".to_owned());
        }
        if index >= count {
            return Err(format!(
                "shard index {index} is not below the number of shards {count} (indices count from 0)"
            ));
        }
        Ok(Shard { index, count })
    }

    /// Whether run `run` belongs to this shard: runs are dealt round-robin, so that the
    /// shards of a sweep whose runs grow slower along the swept value finish together.
    pub fn holds(&self, run: u64) -> bool {
        run % self.count == self.index
    }

    /// How many of `total` runs this shard holds.
    pub fn len_of(&self, total: u64) -> u64 {
        total / self.count + u64::from(total % self.count > self.index)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Parses `--shard I/N` or `--shard auto`.
pub fn shard(s: &str) -> Result<ShardArg, String> {
    let s = s.trim();
    if s == "auto" {
        return Ok(ShardArg::Auto);
    }
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("expected I/N (e.g. 0/4) or auto, got '{s}'"))?;
    let whole = |part: &str, what: &str| -> Result<u64, String> {
        part.trim()
            .parse()
            .map_err(|_| format!("{what} '{part}' in '{s}' is not a whole number"))
    };
    let shard = Shard::new(whole(i, "I")?, whole(n, "N")?)?;
    Ok(ShardArg::Fixed(shard))
}

/// Parses a pass rate, a fraction in `0..=1`.
pub fn fraction(s: &str) -> Result<f64, String> {
    let v = parse_finite(s.trim())?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be a fraction from 0 to 1, got {v}"))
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

    /// A small command with one of each argument shape the binaries use.
    #[derive(Debug, clap::Parser)]
    #[command(name = "t", version)]
    struct Cli {
        #[arg(long, value_parser = positive)]
        dt: Option<f64>,
        #[arg(long, value_enum)]
        role: Option<Role>,
        #[arg(long, required = true)]
        run_id: Option<String>,
        #[arg(long)]
        out: Option<String>,
    }

    #[derive(Debug, Clone, clap::ValueEnum)]
    enum Role {
        Plant,
        Controller,
    }

    fn message(args: &[&str]) -> String {
        use clap::Parser;
        let mut argv = vec!["t", "--run-id", "x"];
        if args.first() == Some(&"--no-run-id") {
            argv.truncate(1);
        } else {
            argv.extend_from_slice(args);
        }
        match Cli::try_parse_from(argv) {
            Ok(cli) => panic!("parsed {cli:?}"),
            Err(e) => one_line(&e),
        }
    }

    #[test]
    fn clap_errors_are_one_line_naming_the_argument() {
        assert_eq!(message(&["--bogus"]), "unexpected argument '--bogus' found");
        assert_eq!(
            message(&["--dt", "0"]),
            "invalid value '0' for '--dt <DT>': must be > 0, got 0"
        );
        assert_eq!(
            message(&["--role", "x"]),
            "invalid value 'x' for '--role <ROLE>' (possible values: plant, controller)"
        );
        assert_eq!(
            message(&["--out"]),
            "a value is required for '--out <OUT>' but none was supplied"
        );
        assert_eq!(
            message(&["--no-run-id"]),
            "the following required arguments were not provided: --run-id <RUN_ID>"
        );
        for args in [&["--bogus"][..], &["--dt", "x"], &["--role", "x"]] {
            assert!(!message(args).contains('\n'), "{args:?}");
        }
    }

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
    fn shards_deal_runs_round_robin_and_reject_bad_specs() {
        let Ok(ShardArg::Fixed(sh)) = shard("2/3") else {
            panic!("valid shard")
        };
        let held: Vec<u64> = (0..10).filter(|r| sh.holds(*r)).collect();
        assert_eq!(held, vec![2, 5, 8]);
        assert_eq!(sh.len_of(10), 3);
        assert_eq!(Shard::WHOLE.len_of(10), 10);
        // Every run in exactly one of N shards, and len_of counts them.
        for n in [1, 3, 7] {
            let mut seen = [0u32; 17];
            for i in 0..n {
                let sh = Shard { index: i, count: n };
                let mine: Vec<u64> = (0..17).filter(|r| sh.holds(*r)).collect();
                assert_eq!(mine.len() as u64, sh.len_of(17));
                for r in mine {
                    seen[r as usize] += 1;
                }
            }
            assert_eq!(seen, [1; 17], "N = {n}");
        }
        assert_eq!(shard(" auto "), Ok(ShardArg::Auto));
        for (bad, why) in [
            ("3/3", "not below"),
            ("0/0", "at least 1"),
            ("x/2", "'x'"),
            ("1", "I/N"),
            ("-1/2", "'-1'"),
            ("1/2/3", "'2/3'"),
        ] {
            let e = shard(bad).expect_err(bad);
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn shard_auto_reads_slurm_then_kubernetes() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| (*v).to_owned())
            }
        };
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("JOB_COMPLETION_INDEX", "0"),
        ]);
        assert_eq!(Shard::from_env(slurm), Ok(Shard { index: 1, count: 4 }));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "2"), ("FEASIBLE_SHARD_COUNT", "3")]);
        assert_eq!(Shard::from_env(k8s), Ok(Shard { index: 2, count: 3 }));
        let cases: [(&'static [(&'static str, &'static str)], &str); 5] = [
            (&[], "neither"),
            (&[("SLURM_ARRAY_TASK_ID", "1")], "SLURM_ARRAY_TASK_COUNT"),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "4"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ],
                "not below",
            ),
            (&[("JOB_COMPLETION_INDEX", "x")], "'x'"),
            (&[("JOB_COMPLETION_INDEX", "1")], "FEASIBLE_SHARD_COUNT"),
        ];
        for (vars, why) in cases {
            let e = Shard::from_env(env(vars)).expect_err(why);
            assert!(e.contains(why), "{vars:?}: {e}");
        }
        assert_eq!(fraction("0.95"), Ok(0.95));
        assert!(fraction("1.5").is_err() && fraction("-0.1").is_err() && fraction("nan").is_err());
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
