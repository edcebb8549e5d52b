//! The learning curve: one CSV row per evaluation and agent, appended under an exclusive file lock (the evaluators of a run's agents share one file), with a header when the file is new.
//!
//! Columns: `env_steps,success_rate,mean_return,weight_version,wall_time_s,agent`.
//! A file begun before the `agent` column existed keeps its five columns: rows
//! of agent 0 are appended to it as before, and [`read_rows`] reads both.

use crate::error::{Error, Result};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The header line of a curve file.
pub const HEADER: &str = "env_steps,success_rate,mean_return,weight_version,wall_time_s,agent";
/// The header of a curve file written before runs had several agents (agent 0 throughout).
pub const LEGACY_HEADER: &str = "env_steps,success_rate,mean_return,weight_version,wall_time_s";

/// One evaluation of one agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveRow {
    /// Environment transitions the shards had counted (for the agent) when the evaluation began.
    pub env_steps: u64,
    /// Fraction of test episodes that reached the goal.
    pub success_rate: f64,
    /// Undiscounted return under the episode's plan, averaged over the test episodes.
    pub mean_return: f64,
    /// Version of the weights evaluated (0: no weights yet, uniform random actions).
    pub weight_version: u64,
    /// Seconds since the evaluator started.
    pub wall_time_s: f64,
    /// The agent of the run's group that was evaluated (0 in a one-agent run).
    pub agent: u32,
}

/// Appends `row` to the CSV file at `path` under an exclusive lock, writing
/// [`HEADER`] first when the file is new or empty. A legacy five-column file
/// takes rows of agent 0 only.
pub fn append_row(path: &Path, row: &CurveRow) -> Result<()> {
    let io = |e: std::io::Error| Error::io(path.display().to_string(), &e);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .read(true)
        .append(true)
        .open(path)
        .map_err(io)?;
    file.lock().map_err(io)?;
    let mut first = String::new();
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    (&file)
        .take(HEADER.len() as u64 + 2)
        .read_to_string(&mut first)
        .map_err(io)?;
    let header = first.lines().next().unwrap_or("");
    let legacy = header == LEGACY_HEADER;
    if legacy && row.agent != 0 {
        return Err(Error::invalid(
            "curve",
            format!(
                "{}: a five-column curve file (written before runs had agents) takes no rows of agent {}",
                path.display(),
                row.agent
            ),
        ));
    }
    let mut text = String::new();
    if first.is_empty() {
        text.push_str(HEADER);
        text.push('\n');
    }
    text.push_str(&format!(
        "{},{:.6},{:.6},{},{:.3}",
        row.env_steps, row.success_rate, row.mean_return, row.weight_version, row.wall_time_s
    ));
    if !legacy {
        text.push_str(&format!(",{}", row.agent));
    }
    text.push('\n');
    file.write_all(text.as_bytes()).map_err(io)?;
    file.flush().map_err(io)
    // the lock goes with the file
}

/// Reads a curve file back (for tests and `l2e plot`): the rows after the
/// header, of either header ([`HEADER`], or [`LEGACY_HEADER`] as agent 0).
pub fn read_rows(path: &Path) -> Result<Vec<CurveRow>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| Error::io(path.display().to_string(), &e))?;
    let mut lines = text.lines();
    let width = match lines.next() {
        Some(HEADER) => 6,
        Some(LEGACY_HEADER) => 5,
        other => {
            return Err(Error::invalid(
                "curve",
                format!("{}: header {other:?}, expected {HEADER:?}", path.display()),
            ));
        }
    };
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
            if f.len() != width {
                return Err(bad());
            }
            Ok(CurveRow {
                env_steps: f[0].parse().map_err(|_| bad())?,
                success_rate: f[1].parse().map_err(|_| bad())?,
                mean_return: f[2].parse().map_err(|_| bad())?,
                weight_version: f[3].parse().map_err(|_| bad())?,
                wall_time_s: f[4].parse().map_err(|_| bad())?,
                agent: if width == 6 {
                    f[5].parse().map_err(|_| bad())?
                } else {
                    0
                },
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
            agent: 0,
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

    #[test]
    fn agents_share_a_file_and_legacy_files_stay_five_columns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        let row = |agent| CurveRow {
            env_steps: 1000,
            success_rate: 0.5,
            mean_return: 2.0,
            weight_version: 3,
            wall_time_s: 1.0,
            agent,
        };
        // evaluators of three agents appending at once: one header, every row whole
        std::thread::scope(|s| {
            for g in 0..3u32 {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..50 {
                        append_row(path, &row(g)).unwrap();
                    }
                });
            }
        });
        let rows = read_rows(&path).unwrap();
        assert_eq!(rows.len(), 150);
        for g in 0..3 {
            assert_eq!(rows.iter().filter(|r| r.agent == g).count(), 50);
        }
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.matches("env_steps").count(), 1);

        let legacy = dir.path().join("old.csv");
        std::fs::write(
            &legacy,
            format!("{LEGACY_HEADER}\n500,0.000000,1.000000,2,3.000\n"),
        )
        .unwrap();
        append_row(&legacy, &row(0)).unwrap();
        assert!(append_row(&legacy, &row(1)).is_err());
        let rows = read_rows(&legacy).unwrap();
        assert_eq!(rows.len(), 2);
        assert!(rows.iter().all(|r| r.agent == 0));
        let text = std::fs::read_to_string(&legacy).unwrap();
        assert!(text.lines().all(|l| l.split(',').count() == 5), "{text}");
    }
}
