//! The CSV sequence format of `kind = "csv"` disturbances: rows `t_s, value`.

use std::path::{Path, PathBuf};

use crate::error::SpecError;

/// A parsed sequence: times strictly increasing, values finite.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvSequence {
    /// The file it came from.
    pub file: PathBuf,
    /// Row times (s), strictly increasing.
    pub times_s: Vec<f64>,
    /// Row values.
    pub values: Vec<f64>,
    /// 1-based file line of each row (for error messages).
    pub lines: Vec<usize>,
}

/// Reads and parses a CSV sequence file.
pub fn load_csv_sequence(path: &Path) -> Result<CsvSequence, SpecError> {
    let text = std::fs::read_to_string(path).map_err(|e| SpecError::Io {
        file: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    parse_csv_sequence(&text, path)
}

/// Parses CSV text: optional header on the first line (any non-numeric first
/// field), `#` comments and blank lines skipped, two comma-separated columns
/// `t_s, value`. Errors give `file:line:column`.
pub fn parse_csv_sequence(text: &str, file: &Path) -> Result<CsvSequence, SpecError> {
    let err = |line: usize, column: usize, reason: String| SpecError::Csv {
        file: file.to_path_buf(),
        line,
        column,
        reason,
    };
    let mut times_s = Vec::new();
    let mut values = Vec::new();
    let mut lines = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        if content.trim().is_empty() {
            continue;
        }
        let mut fields = Vec::with_capacity(2);
        let mut col = 1;
        for f in content.split(',') {
            let lead = f.chars().take_while(|c| c.is_whitespace()).count();
            fields.push((col + lead, f.trim()));
            col += f.chars().count() + 1;
        }
        let first_is_number = fields
            .first()
            .is_some_and(|(_, f)| f.parse::<f64>().is_ok());
        if times_s.is_empty() && !first_is_number && i == first_data_line(text) {
            continue; // header
        }
        if fields.len() != 2 {
            return Err(err(
                line_no,
                1,
                format!("expected 2 columns `t_s, value`, found {}", fields.len()),
            ));
        }
        let mut nums = [0.0; 2];
        for (k, (c, f)) in fields.iter().enumerate() {
            let v: f64 = f
                .parse()
                .map_err(|_| err(line_no, *c, format!("`{f}` is not a number")))?;
            if !v.is_finite() {
                return Err(err(line_no, *c, format!("`{f}` is not finite")));
            }
            nums[k] = v;
        }
        if let Some(&last) = times_s.last()
            && nums[0] <= last
        {
            return Err(err(
                line_no,
                fields.first().map_or(1, |(c, _)| *c),
                format!(
                    "time {} is not after the previous row's time {last}",
                    nums[0]
                ),
            ));
        }
        times_s.push(nums[0]);
        values.push(nums[1]);
        lines.push(line_no);
    }
    if times_s.is_empty() {
        return Err(err(1, 1, "no data rows".into()));
    }
    Ok(CsvSequence {
        file: file.to_path_buf(),
        times_s,
        values,
        lines,
    })
}

fn first_data_line(text: &str) -> usize {
    text.lines()
        .position(|l| !l.split('#').next().unwrap_or("").trim().is_empty())
        .unwrap_or(0)
}
