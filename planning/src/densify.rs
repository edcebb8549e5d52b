//! Equal arc-length resampling of a polyline in any dimension: the last step of both planners.

/// Samples `n >= 2` points of the polyline through `points` at equal spacing
/// of arc length (cumulative Euclidean length over all `D` dimensions), the
/// first and last points included exactly, and returns them row-major
/// (`n * D` values).
///
/// Zero-length segments are skipped; a polyline of zero length gives `n`
/// copies of its first point (its last point in the last row). Lengths are
/// accumulated in f64 so that the spacing stays equal to f32 precision.
///
/// # Panics
/// When `points` is empty or `n < 2` (the planners check both first).
pub fn resample<const D: usize>(points: &[[f32; D]], n: usize) -> Vec<f32> {
    assert!(!points.is_empty(), "resample needs at least one point");
    assert!(n >= 2, "resample needs n >= 2");
    let mut cum = Vec::with_capacity(points.len());
    cum.push(0.0f64);
    for w in points.windows(2) {
        let d2: f64 = (0..D)
            .map(|i| {
                let d = f64::from(w[1][i]) - f64::from(w[0][i]);
                d * d
            })
            .sum();
        cum.push(cum.last().copied().unwrap_or(0.0) + d2.sqrt());
    }
    let total = cum[cum.len() - 1];
    let last = points.len() - 1;
    let mut out = Vec::with_capacity(n * D);
    out.extend_from_slice(&points[0]);
    let mut j = 0;
    for k in 1..n - 1 {
        let s = total * k as f64 / (n - 1) as f64;
        while j + 1 < last && cum[j + 1] < s {
            j += 1;
        }
        let seg = cum[(j + 1).min(last)] - cum[j];
        let t = if seg > 0.0 {
            ((s - cum[j]) / seg).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (points[j], points[(j + 1).min(last)]);
        for i in 0..D {
            let (a, b) = (f64::from(a[i]), f64::from(b[i]));
            out.push((a + t * (b - a)) as f32);
        }
    }
    out.extend_from_slice(&points[last]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows<const D: usize>(flat: &[f32]) -> Vec<[f32; D]> {
        flat.chunks(D)
            .map(|c| std::array::from_fn(|i| c[i]))
            .collect()
    }

    #[test]
    fn straight_line_is_evenly_split() {
        let out = resample(&[[0.0, 0.0], [1.0, 0.0]], 5);
        assert_eq!(
            out,
            vec![0.0, 0.0, 0.25, 0.0, 0.5, 0.0, 0.75, 0.0, 1.0, 0.0]
        );
    }

    #[test]
    fn corners_and_zero_length_segments() {
        // An L of total length 2 with a repeated corner point.
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let out = rows::<2>(&resample(&pts, 5));
        let want = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.5], [1.0, 1.0]];
        for (o, w) in out.iter().zip(want) {
            assert!(
                (o[0] - w[0]).abs() < 1e-6 && (o[1] - w[1]).abs() < 1e-6,
                "{out:?}"
            );
        }
    }

    #[test]
    fn degenerate_polylines() {
        assert_eq!(
            resample(&[[0.3, 0.4]], 3),
            vec![0.3, 0.4, 0.3, 0.4, 0.3, 0.4]
        );
        assert_eq!(
            resample(&[[0.3, 0.4], [0.3, 0.4]], 2),
            vec![0.3, 0.4, 0.3, 0.4]
        );
    }

    #[test]
    fn endpoints_are_exact() {
        let pts = [[0.1f32, 0.2, 0.3], [0.7, -0.2, 0.3], [0.7, -0.2, 0.9]];
        let out = rows::<3>(&resample(&pts, 7));
        assert_eq!(out[0], pts[0]);
        assert_eq!(out[6], pts[2]);
    }
}
