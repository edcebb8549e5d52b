//! Learning-curve CSV files: `env_steps,success_rate,mean_return,weight_version,wall_time_s[,agent]`, one row per evaluation and agent (files without `agent` are agent 0's).
//!
//! Columns are found by header name, so their order is free and extra columns are ignored. Fields may be
//! double-quoted (`""` escapes a quote). Blank lines are skipped. A last line without a trailing newline
//! that does not parse is taken as torn (a run is still writing it) and dropped; any other bad line is an
//! error naming the file and the line.

use super::{PlotError, Result};
use std::path::Path;

/// The columns every curve file has, in the order this project writes them.
pub const COLUMNS: [&str; 5] = [
    "env_steps",
    "success_rate",
    "mean_return",
    "weight_version",
    "wall_time_s",
];

/// One evaluation of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(
    dead_code,
    reason = "mean_return, weight_version and wall_time_s are for callers such as `l2e up`"
)]
pub struct CurvePoint {
    /// Environment steps taken by the actors when the evaluated weights were current.
    pub env_steps: u64,
    /// Fraction of evaluation episodes that reached the goal, in [0, 1].
    pub success_rate: f64,
    /// Mean undiscounted return of the evaluation episodes.
    pub mean_return: f64,
    /// Version of the evaluated policy weights.
    pub weight_version: u64,
    /// Seconds since the run started.
    pub wall_time_s: f64,
    /// The agent of the run's group evaluated (0 when the file has no `agent` column).
    pub agent: u32,
}

/// The evaluations of one run, in file order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    /// One point per row of the file.
    pub points: Vec<CurvePoint>,
}

impl Curve {
    /// The curve of each agent of the run, by agent (one entry for a one-agent run).
    pub fn by_agent(&self) -> Vec<(u32, Curve)> {
        let mut agents: std::collections::BTreeMap<u32, Curve> = std::collections::BTreeMap::new();
        for p in &self.points {
            agents.entry(p.agent).or_default().points.push(*p);
        }
        if agents.is_empty() {
            return vec![(0, Curve::default())];
        }
        agents.into_iter().collect()
    }
}

/// Reads the curve file at `path`; see the module documentation for what is tolerated.
pub fn read_curve(path: &Path) -> Result<Curve> {
    let text = std::fs::read_to_string(path).map_err(|e| PlotError::Read {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    parse_curve(&text).map_err(|(line, message)| PlotError::Parse {
        path: path.display().to_string(),
        line,
        message,
    })
}

/// Parses curve CSV text; the error is the 1-based line number and what is wrong there.
pub fn parse_curve(text: &str) -> std::result::Result<Curve, (usize, String)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let terminated = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let Some(header) = lines.first() else {
        // An empty file: the run has created it and not written the header yet.
        return Ok(Curve::default());
    };
    let last = lines.len() - 1;
    let names = split_fields(header).map_err(|m| (1, m))?;
    let agent = names.iter().position(|n| n == "agent");
    let index = match column_indices(&names) {
        Ok(index) => index,
        // A header cut short by a writer that is still writing it.
        Err(_) if last == 0 && !terminated => return Ok(Curve::default()),
        Err(m) => return Err((1, m)),
    };
    let mut points = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        match parse_row(line, names.len(), &index, agent) {
            Ok(point) => points.push(point),
            Err(_) if i == last && !terminated => break,
            Err(m) => return Err((i + 1, m)),
        }
    }
    Ok(Curve { points })
}

/// Positions of [`COLUMNS`] in the header.
fn column_indices(names: &[String]) -> std::result::Result<[usize; 5], String> {
    let mut index = [0usize; 5];
    for (slot, want) in index.iter_mut().zip(COLUMNS) {
        *slot = names.iter().position(|n| n == want).ok_or_else(|| {
            format!(
                "header lacks column `{want}` (expected {}, found {})",
                COLUMNS.join(","),
                names.join(",")
            )
        })?;
    }
    Ok(index)
}

fn parse_row(
    line: &str,
    width: usize,
    index: &[usize; 5],
    agent: Option<usize>,
) -> std::result::Result<CurvePoint, String> {
    let fields = split_fields(line)?;
    if fields.len() != width {
        return Err(format!(
            "expected {width} fields as in the header, found {}",
            fields.len()
        ));
    }
    let field = |k: usize| fields[index[k]].as_str();
    let success_rate = parse_f64(COLUMNS[1], field(1))?;
    if !(0.0..=1.0).contains(&success_rate) {
        return Err(format!("success_rate: {success_rate} is outside [0, 1]"));
    }
    Ok(CurvePoint {
        env_steps: parse_u64(COLUMNS[0], field(0))?,
        success_rate,
        mean_return: parse_f64(COLUMNS[2], field(2))?,
        weight_version: parse_u64(COLUMNS[3], field(3))?,
        wall_time_s: parse_f64(COLUMNS[4], field(4))?,
        agent: match agent {
            Some(k) => {
                let v = parse_u64("agent", &fields[k])?;
                u32::try_from(v).map_err(|_| format!("agent: {v} is too large"))?
            }
            None => 0,
        },
    })
}

fn parse_f64(name: &str, s: &str) -> std::result::Result<f64, String> {
    s.parse::<f64>()
        .map_err(|_| format!("{name}: `{s}` is not a number"))
}

/// A count: digits, or a whole non-negative number in float notation such as `1e6` or `2000.0`.
fn parse_u64(name: &str, s: &str) -> std::result::Result<u64, String> {
    if let Ok(v) = s.parse::<u64>() {
        return Ok(v);
    }
    match s.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.fract() == 0.0 && v < u64::MAX as f64 => Ok(v as u64),
        _ => Err(format!("{name}: `{s}` is not a non-negative whole number")),
    }
}

/// Splits one CSV line into trimmed fields, honouring double quotes.
fn split_fields(line: &str) -> std::result::Result<Vec<String>, String> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut was_quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.trim().is_empty() && !was_quoted => {
                field.clear();
                quoted = true;
                was_quoted = true;
            }
            (false, ',') => {
                fields.push(finish(&field, was_quoted));
                field.clear();
                was_quoted = false;
            }
            (false, c) => field.push(c),
        }
    }
    if quoted {
        return Err("unterminated quoted field".into());
    }
    fields.push(finish(&field, was_quoted));
    Ok(fields)
}

fn finish(field: &str, was_quoted: bool) -> String {
    if was_quoted {
        field.trim_end().to_owned()
    } else {
        field.trim().to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "env_steps,success_rate,mean_return,weight_version,wall_time_s\n";
    const HEADER_AGENT: &str =
        "env_steps,success_rate,mean_return,weight_version,wall_time_s,agent\n";

    #[test]
    fn good_rows_parse_in_order() {
        let text = format!("{HEADER}1000,0.25,-3.5,2,10.5\n2000,0.5,1e1,4,20\r\n");
        let curve = parse_curve(&text).unwrap();
        assert_eq!(
            curve.points,
            vec![
                CurvePoint {
                    env_steps: 1000,
                    success_rate: 0.25,
                    mean_return: -3.5,
                    weight_version: 2,
                    wall_time_s: 10.5,
                    agent: 0,
                },
                CurvePoint {
                    env_steps: 2000,
                    success_rate: 0.5,
                    mean_return: 10.0,
                    weight_version: 4,
                    wall_time_s: 20.0,
                    agent: 0,
                },
            ]
        );
    }

    #[test]
    fn extra_and_reordered_columns_are_tolerated() {
        let text = "seed,wall_time_s,note,env_steps,weight_version,mean_return,success_rate\n\
                    7,1.5,\"a, quoted \"\"note\"\"\",300,1,0.0,1\n\n7,2.5,plain,600,2,0.5,0.75\n";
        let curve = parse_curve(text).unwrap();
        assert_eq!(curve.points.len(), 2);
        assert_eq!(curve.points[0].env_steps, 300);
        assert_eq!(curve.points[0].success_rate, 1.0);
        assert_eq!(curve.points[0].wall_time_s, 1.5);
        assert_eq!(curve.points[1].env_steps, 600);
        assert_eq!(curve.points[1].success_rate, 0.75);
        assert_eq!(curve.points[1].mean_return, 0.5);
    }

    #[test]
    fn a_torn_last_line_is_dropped() {
        for torn in ["3000,0.7", "3000,0.7,1.0,6,", "3000,0.7,1.0,6,3x", "30"] {
            let text = format!("{HEADER}1000,0.25,-3.5,2,10.5\n2000,0.5,1,4,20\n{torn}");
            let curve = parse_curve(&text).unwrap();
            assert_eq!(curve.points.len(), 2, "{torn:?}");
        }
        // An unterminated last line that is whole is kept.
        let text = format!("{HEADER}1000,0.25,-3.5,2,10.5\n2000,0.5,1,4,20");
        assert_eq!(parse_curve(&text).unwrap().points.len(), 2);
        // A file being created: empty, or its header still being written.
        assert!(parse_curve("").unwrap().points.is_empty());
        assert!(parse_curve("env_steps,succ").unwrap().points.is_empty());
        assert!(parse_curve(HEADER).unwrap().points.is_empty());
    }

    #[test]
    fn a_bad_number_names_its_line() {
        let text = format!("{HEADER}1000,0.25,-3.5,2,10.5\n2000,abc,1,4,20\n3000,0.5,1,4,20\n");
        let (line, message) = parse_curve(&text).unwrap_err();
        assert_eq!(line, 3);
        assert!(
            message.contains("success_rate") && message.contains("abc"),
            "{message}"
        );

        // Even on the last line, when it is terminated (so not torn).
        let text = format!("{HEADER}1000,0.25,-3.5,2,10.5\n2000,0.5,1,-4,20\n");
        let (line, message) = parse_curve(&text).unwrap_err();
        assert_eq!(line, 3);
        assert!(message.contains("weight_version"), "{message}");

        let text = format!("{HEADER}1000,1.5,-3.5,2,10.5\n");
        assert_eq!(parse_curve(&text).unwrap_err().0, 2);
        let text = format!("{HEADER}1000,0.5,-3.5,2\n2000,0.5,1,4,20\n");
        let (line, message) = parse_curve(&text).unwrap_err();
        assert_eq!(line, 2);
        assert!(message.contains("expected 5 fields"), "{message}");
    }

    #[test]
    fn a_header_without_the_columns_is_line_one() {
        let (line, message) = parse_curve("steps,success\n1,0.5\n").unwrap_err();
        assert_eq!(line, 1);
        assert!(message.contains("env_steps"), "{message}");
    }

    #[test]
    fn read_curve_names_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        std::fs::write(&path, format!("{HEADER}1,0.5,0,1,1\n2,0.5,x,1,1\n")).unwrap();
        let message = read_curve(&path).unwrap_err().to_string();
        assert!(message.contains("curve.csv:3:"), "{message}");
        assert!(message.contains("mean_return"), "{message}");
        let missing = read_curve(&dir.path().join("absent.csv")).unwrap_err();
        assert!(missing.to_string().contains("absent.csv"), "{missing}");
    }

    #[test]
    fn an_agent_column_splits_the_curve_by_agent() {
        let text = format!(
            "{HEADER_AGENT}1000,0.25,-3.5,2,10.5,0\n1000,0.5,1,2,10.6,2\n2000,0.75,1,4,20,0\n"
        );
        let curve = parse_curve(&text).unwrap();
        let agents = curve.by_agent();
        assert_eq!(
            agents
                .iter()
                .map(|(g, c)| (*g, c.points.len()))
                .collect::<Vec<_>>(),
            vec![(0, 2), (2, 1)]
        );
        assert_eq!(agents[1].1.points[0].success_rate, 0.5);
        // a file without the column is agent 0's
        let legacy = parse_curve(&format!("{HEADER}1000,0.25,-3.5,2,10.5\n")).unwrap();
        assert_eq!(legacy.by_agent().len(), 1);
        assert_eq!(legacy.points[0].agent, 0);
        assert!(parse_curve(&format!("{HEADER_AGENT}1000,0.25,-3.5,2,10.5,x\n")).is_err());
    }
}
