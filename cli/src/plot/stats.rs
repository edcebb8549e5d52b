//! Mean and standard error of the mean across seeds, on the union of the runs' x points.
//!
//! Each run is interpolated linearly at every x of the union that lies within its own x range (a run is
//! not extrapolated past its first or last evaluation, so a run still going counts only where it has
//! data). When all runs share their x points this is exactly the per-point mean. The standard error is
//! the sample standard deviation (n - 1 in the denominator) over sqrt(n), and 0 where n = 1.

use super::{Curve, CurvePoint};

/// Success rate against environment steps, sorted by x, one y per distinct x.
pub type Xy = Vec<(f64, f64)>;

/// The points of `curve` as `(env_steps, success_rate)` sorted by x; rows with the same x are averaged.
pub fn sorted_xy(curve: &Curve) -> Xy {
    sorted_xy_of(curve, |p| p.success_rate)
}

/// The same with `y` taken from each point by `field` (for example the mean return); points
/// whose `y` is not a number (a measure the evaluation did not record) are left out.
pub fn sorted_xy_of(curve: &Curve, field: impl Fn(&CurvePoint) -> f64) -> Xy {
    let mut pts: Vec<(f64, f64)> = curve
        .points
        .iter()
        .map(|p| (p.env_steps as f64, field(p)))
        .filter(|p| p.1.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Xy = Vec::with_capacity(pts.len());
    let mut i = 0;
    while i < pts.len() {
        let j = i + pts[i..].iter().take_while(|p| p.0 == pts[i].0).count();
        let mean = pts[i..j].iter().map(|p| p.1).sum::<f64>() / (j - i) as f64;
        out.push((pts[i].0, mean));
        i = j;
    }
    out
}

/// The value of `run` at `x` by linear interpolation, or `None` outside its x range.
pub fn interpolate(run: &[(f64, f64)], x: f64) -> Option<f64> {
    let (first, last) = (run.first()?, run.last()?);
    if x < first.0 || x > last.0 {
        return None;
    }
    let k = run.partition_point(|p| p.0 < x);
    let hi = run[k];
    if hi.0 == x || k == 0 {
        return Some(hi.1);
    }
    let lo = run[k - 1];
    let t = (x - lo.0) / (hi.0 - lo.0);
    Some(lo.1 + t * (hi.1 - lo.1))
}

/// The mean curve of several runs with its standard error.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeanSem {
    /// Union of the runs' x points, ascending.
    pub x: Vec<f64>,
    /// Mean over the runs that cover each x.
    pub mean: Vec<f64>,
    /// Standard error of that mean.
    pub sem: Vec<f64>,
    /// How many runs cover each x.
    pub n: Vec<usize>,
}

/// Mean and standard error of `runs` (each as from [`sorted_xy`]); see the module documentation.
pub fn mean_sem(runs: &[Xy]) -> MeanSem {
    let mut xs: Vec<f64> = runs.iter().flatten().map(|p| p.0).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut out = MeanSem::default();
    for x in xs {
        let ys: Vec<f64> = runs.iter().filter_map(|r| interpolate(r, x)).collect();
        let n = ys.len();
        if n == 0 {
            continue;
        }
        let mean = ys.iter().sum::<f64>() / n as f64;
        let sem = if n > 1 {
            let var = ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            (var / n as f64).sqrt()
        } else {
            0.0
        };
        out.x.push(x);
        out.mean.push(mean);
        out.sem.push(sem);
        out.n.push(n);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::CurvePoint;

    fn curve(pts: &[(u64, f64)]) -> Curve {
        Curve {
            points: pts
                .iter()
                .map(|&(env_steps, success_rate)| {
                    CurvePoint::new(env_steps, success_rate, 0.0, 0, 0.0, 0)
                })
                .collect(),
        }
    }

    #[test]
    fn sorted_xy_sorts_and_merges_repeated_steps() {
        let c = curve(&[(20, 0.5), (10, 0.1), (20, 0.7)]);
        assert_eq!(sorted_xy(&c), vec![(10.0, 0.1), (20.0, 0.6)]);
        // a measure an evaluation did not record leaves no point
        let progress = sorted_xy_of(&c, |p| p.plan_progress.unwrap_or(f64::NAN));
        assert!(progress.is_empty(), "{progress:?}");
        let mut some = c.clone();
        some.points[1].plan_progress = Some(0.25);
        let progress = sorted_xy_of(&some, |p| p.plan_progress.unwrap_or(f64::NAN));
        assert_eq!(progress, vec![(10.0, 0.25)]);
    }

    #[test]
    fn common_x_gives_the_pointwise_mean_and_sem() {
        let runs = [
            vec![(0.0, 0.0), (10.0, 0.2)],
            vec![(0.0, 0.0), (10.0, 0.4)],
            vec![(0.0, 0.0), (10.0, 0.6)],
        ];
        let m = mean_sem(&runs);
        assert_eq!(m.x, vec![0.0, 10.0]);
        assert_eq!(m.n, vec![3, 3]);
        assert!((m.mean[1] - 0.4).abs() < 1e-12);
        // sample std of {0.2, 0.4, 0.6} is 0.2; sem = 0.2 / sqrt(3)
        assert!((m.sem[1] - 0.2 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(m.sem[0], 0.0);
    }

    #[test]
    fn union_x_interpolates_and_does_not_extrapolate() {
        let runs = [vec![(0.0, 0.0), (10.0, 1.0)], vec![(5.0, 0.0), (20.0, 0.0)]];
        let m = mean_sem(&runs);
        assert_eq!(m.x, vec![0.0, 5.0, 10.0, 20.0]);
        assert_eq!(m.n, vec![1, 2, 2, 1]);
        assert!((m.mean[1] - 0.25).abs() < 1e-12); // (0.5 + 0) / 2
        assert!((m.mean[2] - 0.5).abs() < 1e-12);
        assert_eq!(m.mean[3], 0.0);
        assert_eq!(interpolate(&runs[0], 2.5), Some(0.25));
        assert_eq!(interpolate(&runs[0], 11.0), None);
        assert_eq!(interpolate(&[], 1.0), None);
    }
}
