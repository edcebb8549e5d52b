//! A run's learning curve as the plots take it: the rows of its `curve.csv` (read by [`l2e_core::curve`], the file's one reader) split by agent.

use super::{PlotError, Result};
use std::path::Path;

/// One evaluation of a run: a row of `curve.csv`.
pub use l2e_core::curve::CurveRow as CurvePoint;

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

/// Reads the curve file at `path` (what is tolerated: [`l2e_core::curve`]).
pub fn read_curve(path: &Path) -> Result<Curve> {
    match l2e_core::curve::read_rows(path) {
        Ok(points) => Ok(Curve { points }),
        Err(l2e_core::Error::Curve { path, line, reason }) => Err(PlotError::Parse {
            path,
            line: line as usize,
            message: reason,
        }),
        Err(e) => Err(PlotError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER_AGENT: &str =
        "env_steps,success_rate,mean_return,weight_version,wall_time_s,agent\n";

    #[test]
    fn read_curve_names_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        std::fs::write(
            &path,
            "env_steps,success_rate,mean_return,weight_version,wall_time_s\n1,0.5,0,1,1\n2,0.5,x,1,1\n",
        )
        .unwrap();
        let err = read_curve(&path).unwrap_err();
        assert!(matches!(err, PlotError::Parse { line: 3, .. }), "{err:?}");
        let message = err.to_string();
        assert!(message.contains("curve.csv:3:"), "{message}");
        assert!(message.contains("mean_return"), "{message}");
        let missing = read_curve(&dir.path().join("absent.csv")).unwrap_err();
        assert!(matches!(missing, PlotError::Read { .. }), "{missing:?}");
        assert!(missing.to_string().contains("absent.csv"), "{missing}");
    }

    #[test]
    fn an_agent_column_splits_the_curve_by_agent() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.csv");
        std::fs::write(
            &path,
            format!(
                "{HEADER_AGENT}1000,0.25,-3.5,2,10.5,0\n1000,0.5,1,2,10.6,2\n2000,0.75,1,4,20,0\n"
            ),
        )
        .unwrap();
        let curve = read_curve(&path).unwrap();
        let agents = curve.by_agent();
        assert_eq!(
            agents
                .iter()
                .map(|(g, c)| (*g, c.points.len()))
                .collect::<Vec<_>>(),
            vec![(0, 2), (2, 1)]
        );
        assert_eq!(agents[1].1.points[0].success_rate, 0.5);
        assert_eq!(Curve::default().by_agent().len(), 1);
    }
}
