//! Checks shared by the planners' unit tests: states on the polyline at equal arc-length spacing.

/// Euclidean distance of two points.
pub fn dist(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// Distance from `p` to the segment `a`-`b`.
fn point_segment_dist(p: &[f32], a: &[f32], b: &[f32]) -> f32 {
    let ab: Vec<f32> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let len2: f32 = ab.iter().map(|v| v * v).sum();
    let t = if len2 > 0.0 {
        let ap: f32 = a
            .iter()
            .zip(p)
            .zip(&ab)
            .map(|((x, y), d)| (y - x) * d)
            .sum();
        (ap / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q: Vec<f32> = a.iter().zip(&ab).map(|(x, d)| x + t * d).collect();
    dist(p, &q)
}

/// Asserts that the row-major `states` (dimension `dim`) start and end at the
/// polyline's ends, lie on it, and are spaced equally by arc length: two
/// consecutive states on one segment are exactly `total / (L - 1)` apart
/// (within `tol`), two that straddle a waypoint are no farther apart.
pub fn assert_equal_arc_spacing(states: &[f32], dim: usize, polyline: &[&[f32]], tol: f32) {
    let rows: Vec<&[f32]> = states.chunks(dim).collect();
    let n = rows.len();
    assert_eq!(
        rows[0], polyline[0],
        "first state is not the polyline's start"
    );
    assert_eq!(
        rows[n - 1],
        polyline[polyline.len() - 1],
        "last state is not the polyline's end"
    );
    let mut cum = vec![0.0f32];
    for w in polyline.windows(2) {
        cum.push(cum[cum.len() - 1] + dist(w[0], w[1]));
    }
    let total = cum[cum.len() - 1];
    let spacing = total / (n - 1) as f32;
    for (k, r) in rows.iter().enumerate() {
        let off = polyline
            .windows(2)
            .map(|w| point_segment_dist(r, w[0], w[1]))
            .fold(f32::INFINITY, f32::min);
        assert!(off < tol, "state {k} is {off} off the polyline");
    }
    let mut straddling = 0;
    for k in 0..n - 1 {
        let d = dist(rows[k], rows[k + 1]);
        let (s0, s1) = (k as f32 * spacing, (k + 1) as f32 * spacing);
        // A waypoint inside (s0, s1) makes the pair a chord across a corner;
        // one within `margin` of an end shortens the chord by less than that.
        let margin = 1e-5;
        let corner = cum.iter().any(|&c| c > s0 + margin && c < s1 - margin);
        if corner {
            straddling += 1;
            assert!(
                d <= spacing + tol,
                "states {k}, {} straddle a corner but are {d} apart (spacing {spacing})",
                k + 1
            );
        } else {
            assert!(
                (d - spacing).abs() <= tol,
                "states {k}, {} are {d} apart, spacing is {spacing}",
                k + 1
            );
        }
    }
    if n > 2 * polyline.len() {
        assert!(
            straddling < n - 1,
            "every pair straddles a corner: nothing was checked"
        );
    }
}
