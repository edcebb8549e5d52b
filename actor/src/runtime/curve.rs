//! The learning curve: one CSV row per evaluation, appended (with a header when the file is new).

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// The header line of a curve file.
pub const HEADER: &str = "env_steps,success_rate,mean_return,weight_version,wall_time_s";

/// One evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveRow {
    /// Environment transitions the shards had counted when the evaluation began.
    pub env_steps: u64,
    /// Fraction of test episodes that reached the goal.
    pub success_rate: f64,
    /// Undiscounted return under the episode's plan, averaged over the test episodes.
    pub mean_return: f64,
    /// Version of the weights evaluated (0: no weights yet, uniform random actions).
    pub weight_version: u64,
    /// Seconds since the evaluator started.
    pub wall_time_s: f64,
}

/// Appends `row` to the CSV file at `path`, writing [`HEADER`] first when the file is new or empty.
pub fn append_row(path: &Path, row: &CurveRow) -> Result<()> {
    let io = |e: std::io::Error| Error::io(path.display().to_string(), &e);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io)?;
    let mut text = String::new();
    if file.metadata().map_err(io)?.len() == 0 {
        text.push_str(HEADER);
        text.push('\n');
    }
    text.push_str(&format!(
        "{},{:.6},{:.6},{},{:.3}\n",
        row.env_steps, row.success_rate, row.mean_return, row.weight_version, row.wall_time_s
    ));
    file.write_all(text.as_bytes()).map_err(io)?;
    file.flush().map_err(io)
}

/// Reads a curve file back (for tests and `l2e plot`): the rows after the header.
pub fn read_rows(path: &Path) -> Result<Vec<CurveRow>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| Error::io(path.display().to_string(), &e))?;
    let mut lines = text.lines();
    match lines.next() {
        Some(HEADER) => {}
        other => {
            return Err(Error::invalid(
                "curve",
                format!("{}: header {other:?}, expected {HEADER:?}", path.display()),
            ));
        }
    }
    lines
        .enumerate()
        .map(|(i, line)| {
            let bad = || {
                Error::invalid(
                    "curve",
                    format!("{}: row {} is malformed: {line:?}", path.display(), i + 1),
                )
            };
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 5 {
                return Err(bad());
            }
            Ok(CurveRow {
                env_steps: f[0].parse().map_err(|_| bad())?,
                success_rate: f[1].parse().map_err(|_| bad())?,
                mean_return: f[2].parse().map_err(|_| bad())?,
                weight_version: f[3].parse().map_err(|_| bad())?,
                wall_time_s: f[4].parse().map_err(|_| bad())?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_append_under_one_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/curve.csv");
        let row = CurveRow {
            env_steps: 500,
            success_rate: 0.25,
            mean_return: -3.5,
            weight_version: 7,
            wall_time_s: 1.5,
        };
        append_row(&path, &row).unwrap();
        append_row(
            &path,
            &CurveRow {
                env_steps: 1000,
                ..row
            },
        )
        .unwrap();
        let rows = read_rows(&path).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0], row);
        assert_eq!(rows[1].env_steps, 1000);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.matches("env_steps").count(), 1);
    }
}
