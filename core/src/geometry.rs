//! Scenario geometry shared by planner, actors and evaluation: table, box, finger, bar, maze rectangles, collision tests.
//!
//! Pushing coordinates follow the reference: the finger's height is "relative z"
//! (absolute z minus [`FINGER_Z_ORIGIN`]); the box's z is absolute (0.65 at rest).

use rand::Rng;

/// Half extents of the table (full 3.0 x 3.0 x 0.1).
pub const TABLE_HALF_EXTENTS: [f32; 3] = [1.5, 1.5, 0.05];
/// Height of the table's centre.
pub const TABLE_CENTER_Z: f32 = 0.5;
/// Height of the table's top surface.
pub const TABLE_TOP_Z: f32 = 0.55;
/// Friction coefficient of the table.
pub const TABLE_FRICTION: f32 = 1.0;

/// Half extents of the box (full 0.4 x 0.4 x 0.2), rounded edges included.
pub const BOX_HALF_EXTENTS: [f32; 3] = [0.2, 0.2, 0.1];
/// Radius of the box's rounded edges.
pub const BOX_BORDER_RADIUS: f32 = 0.05;
/// Mass of the box.
pub const BOX_MASS: f32 = 1.0;
/// Friction coefficient of the box.
pub const BOX_FRICTION: f32 = 0.1;
/// Height of the box's centre when it rests on the table.
pub const BOX_REST_Z: f32 = 0.65;

/// Radius of the finger sphere.
pub const FINGER_RADIUS: f32 = 0.06;
/// Friction coefficient of the finger.
pub const FINGER_FRICTION: f32 = 0.1;
/// Absolute height that relative z is measured from.
pub const FINGER_Z_ORIGIN: f32 = 0.5;
/// Nominal relative height of the finger.
pub const FINGER_Z_NOMINAL: f32 = 0.14;
/// Open range (min, max) of the finger's relative height.
pub const FINGER_Z_RANGE: (f32, f32) = (0.08, 1.0);
/// The finger's |x| and |y| must stay below this.
pub const FINGER_XY_LIMIT: f32 = 1.7;

/// Each action component lies in [-ACTION_LIMIT, ACTION_LIMIT] (pushing and maze).
pub const ACTION_LIMIT: f32 = 0.1;
/// Physics sub-steps per environment step (pushing).
pub const SUBSTEPS: usize = 50;
/// Duration of one physics sub-step in seconds.
pub const SUBSTEP_DT: f32 = 0.01;

/// Box starts and goals are drawn uniformly in [-R, R]^2.
pub const BOX_SAMPLE_RANGE: f32 = 1.3;
/// Random finger starts (when not fixed) are drawn uniformly in [-R, R]^2.
pub const FINGER_SAMPLE_RANGE: f32 = 1.0;
/// Finger and box do not overlap at reset when some |finger - box| xy component exceeds this.
pub const FINGER_BOX_MIN_SEPARATION: f32 = 0.21;

/// Centre of the obstacle bar (absolute z: it stands on the table).
pub const BAR_CENTER: [f32; 3] = [0.0, 0.2, 0.65];
/// Half extents of the obstacle bar (full 1.5 x 0.1 x 0.2).
pub const BAR_HALF_EXTENTS: [f32; 3] = [0.75, 0.05, 0.1];
/// Clearance the box keeps from the bar at a feasible start.
pub const BOX_BAR_CLEARANCE: f32 = 0.2;

/// Pushing success: box xy within this distance of the goal.
pub const PUSH_SUCCESS_TOL: f32 = 0.1;
/// Maze success: position within this distance of the goal.
pub const MAZE_SUCCESS_TOL: f32 = 0.05;

/// Number of obstacles drawn per maze episode.
pub const MAZE_OBSTACLES: usize = 3;
/// Minimum side of a maze obstacle.
pub const MAZE_MIN_SIDE: f32 = 0.1;
/// The opposite corner is the first plus uniform(-R, R)^2.
pub const MAZE_CORNER_SPREAD: f32 = 0.5;

/// Whether a finger position (x, y, relative z) is inside the allowed range.
pub fn finger_in_range(f: [f32; 3]) -> bool {
    f[0].abs() < FINGER_XY_LIMIT
        && f[1].abs() < FINGER_XY_LIMIT
        && f[2] > FINGER_Z_RANGE.0
        && f[2] < FINGER_Z_RANGE.1
}

/// Distance from a point to an axis-aligned box given by centre and half extents (0 inside).
fn point_aabb_distance(p: [f32; 3], center: [f32; 3], half: [f32; 3]) -> f32 {
    let mut s = 0.0f32;
    for i in 0..3 {
        let d = ((p[i] - center[i]).abs() - half[i]).max(0.0);
        s += d * d;
    }
    s.sqrt()
}

/// Whether the finger sphere at (x, y, relative z) touches the obstacle bar.
pub fn finger_touches_bar(f: [f32; 3]) -> bool {
    let p = [f[0], f[1], f[2] + FINGER_Z_ORIGIN];
    point_aabb_distance(p, BAR_CENTER, BAR_HALF_EXTENTS) < FINGER_RADIUS
}

/// Gap between the box footprint at `box_xy` and the bar footprint (negative or 0 when they overlap).
///
/// The box (height 0.2, on the table) and the bar (height 0.2, on the table)
/// share their vertical extent, so the test is two-dimensional.
pub fn box_bar_gap(box_xy: [f32; 2]) -> f32 {
    let gx = (box_xy[0] - BAR_CENTER[0]).abs() - BOX_HALF_EXTENTS[0] - BAR_HALF_EXTENTS[0];
    let gy = (box_xy[1] - BAR_CENTER[1]).abs() - BOX_HALF_EXTENTS[1] - BAR_HALF_EXTENTS[1];
    if gx > 0.0 && gy > 0.0 {
        (gx * gx + gy * gy).sqrt()
    } else {
        gx.max(gy)
    }
}

/// Whether the box at `box_xy` touches or overlaps the bar.
pub fn box_touches_bar(box_xy: [f32; 2]) -> bool {
    box_bar_gap(box_xy) <= 0.0
}

/// Whether finger and box are far enough apart at reset (reference 4.1).
pub fn finger_box_separated(finger_xy: [f32; 2], box_xy: [f32; 2]) -> bool {
    (finger_xy[0] - box_xy[0]).abs() > FINGER_BOX_MIN_SEPARATION
        || (finger_xy[1] - box_xy[1]).abs() > FINGER_BOX_MIN_SEPARATION
}

/// Whether an obstacle-pushing start is feasible: the box keeps
/// [`BOX_BAR_CLEARANCE`] from the bar, the finger does not touch it, and the
/// goal box position does not touch it.
pub fn obstacle_start_feasible(finger: [f32; 3], box_xy: [f32; 2], goal_xy: [f32; 2]) -> bool {
    box_bar_gap(box_xy) >= BOX_BAR_CLEARANCE
        && !finger_touches_bar(finger)
        && !box_touches_bar(goal_xy)
}

/// An axis-aligned rectangle of the maze, `x0 <= x1`, `y0 <= y1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rect {
    /// Left edge.
    pub x0: f32,
    /// Bottom edge.
    pub y0: f32,
    /// Right edge.
    pub x1: f32,
    /// Top edge.
    pub y1: f32,
}

impl Rect {
    /// A rectangle from two opposite corners in any order.
    pub fn from_corners(a: [f32; 2], b: [f32; 2]) -> Self {
        Rect {
            x0: a[0].min(b[0]),
            y0: a[1].min(b[1]),
            x1: a[0].max(b[0]),
            y1: a[1].max(b[1]),
        }
    }

    /// Whether the point lies in the rectangle (its boundary included).
    pub fn contains(&self, p: [f32; 2]) -> bool {
        p[0] >= self.x0 && p[0] <= self.x1 && p[1] >= self.y0 && p[1] <= self.y1
    }

    /// Whether the segment from `a` to `b` meets the rectangle (exact slab test).
    pub fn intersects_segment(&self, a: [f32; 2], b: [f32; 2]) -> bool {
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        let lo = [self.x0, self.y0];
        let hi = [self.x1, self.y1];
        for i in 0..2 {
            let d = b[i] - a[i];
            if d == 0.0 {
                if a[i] < lo[i] || a[i] > hi[i] {
                    return false;
                }
            } else {
                let (mut ta, mut tb) = ((lo[i] - a[i]) / d, (hi[i] - a[i]) / d);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    /// Draws one maze obstacle as reference 4.3: a corner uniform in [0, 1]^2,
    /// the opposite corner = corner + uniform(-0.5, 0.5)^2, redrawn until it
    /// lies inside the world with both sides >= 0.1.
    pub fn random_obstacle<R: Rng + ?Sized>(rng: &mut R) -> Self {
        loop {
            let a = [rng.random::<f32>(), rng.random::<f32>()];
            let b = [
                a[0] + rng.random_range(-MAZE_CORNER_SPREAD..MAZE_CORNER_SPREAD),
                a[1] + rng.random_range(-MAZE_CORNER_SPREAD..MAZE_CORNER_SPREAD),
            ];
            let r = Rect::from_corners(a, b);
            if r.x0 >= 0.0
                && r.y0 >= 0.0
                && r.x1 <= 1.0
                && r.y1 <= 1.0
                && r.x1 - r.x0 >= MAZE_MIN_SIDE
                && r.y1 - r.y0 >= MAZE_MIN_SIDE
            {
                return r;
            }
        }
    }
}

/// Whether a point lies in the maze world [0, 1]^2.
pub fn maze_in_world(p: [f32; 2]) -> bool {
    (0.0..=1.0).contains(&p[0]) && (0.0..=1.0).contains(&p[1])
}

/// Whether a maze point is free: inside the world and outside every obstacle.
pub fn maze_point_free(p: [f32; 2], obstacles: &[Rect]) -> bool {
    maze_in_world(p) && !obstacles.iter().any(|r| r.contains(p))
}

/// The published straight-line check: points every `resolution` along the
/// segment from `a` to `b` (both ends included) must all be free.
pub fn maze_segment_free_sampled(
    a: [f32; 2],
    b: [f32; 2],
    obstacles: &[Rect],
    resolution: f32,
) -> bool {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let n = (len / resolution).ceil().max(1.0) as usize;
    (0..=n).all(|i| {
        let t = i as f32 / n as f32;
        maze_point_free(
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])],
            obstacles,
        )
    })
}

/// Exact straight-line check: the segment stays in the world and meets no obstacle.
pub fn maze_segment_free(a: [f32; 2], b: [f32; 2], obstacles: &[Rect]) -> bool {
    maze_in_world(a) && maze_in_world(b) && !obstacles.iter().any(|r| r.intersects_segment(a, b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn finger_range_is_open() {
        assert!(finger_in_range([0.0, 0.0, FINGER_Z_NOMINAL]));
        assert!(!finger_in_range([1.7, 0.0, 0.14]));
        assert!(!finger_in_range([0.0, -1.75, 0.14]));
        assert!(!finger_in_range([0.0, 0.0, 0.08]));
        assert!(!finger_in_range([0.0, 0.0, 1.0]));
    }

    #[test]
    fn bar_collisions() {
        // Finger at nominal height right next to the bar's long side.
        assert!(finger_touches_bar([0.0, 0.2 - 0.05 - 0.05, 0.14]));
        assert!(!finger_touches_bar([0.0, 0.2 - 0.05 - 0.07, 0.14]));
        // Above the bar (bar top at z = 0.75, relative 0.25).
        assert!(!finger_touches_bar([0.0, 0.2, 0.25 + 0.07]));
        assert!(finger_touches_bar([0.74, 0.2, 0.25 + 0.05]));
        // Box footprints.
        assert!(box_touches_bar([0.0, 0.2 - 0.25]));
        assert!(!box_touches_bar([0.0, 0.2 - 0.26]));
        assert!((box_bar_gap([0.0, -0.5]) - 0.45).abs() < 1e-6);
        assert!(obstacle_start_feasible(
            [0.0, 1.0, 0.14],
            [0.0, -0.5],
            [1.2, 1.0]
        ));
        assert!(!obstacle_start_feasible(
            [0.0, 1.0, 0.14],
            [0.0, -0.2],
            [1.2, 1.0]
        ));
        assert!(!obstacle_start_feasible(
            [0.0, 1.0, 0.14],
            [0.0, -0.5],
            [0.0, 0.2]
        ));
    }

    #[test]
    fn segment_tests_agree_on_clear_cases() {
        let obs = [Rect::from_corners([0.4, 0.4], [0.6, 0.6])];
        assert!(!maze_segment_free([0.1, 0.5], [0.9, 0.5], &obs));
        assert!(!maze_segment_free_sampled(
            [0.1, 0.5],
            [0.9, 0.5],
            &obs,
            0.05
        ));
        assert!(maze_segment_free([0.1, 0.1], [0.9, 0.1], &obs));
        assert!(maze_segment_free_sampled(
            [0.1, 0.1],
            [0.9, 0.1],
            &obs,
            0.05
        ));
        // Clipping a corner: exact sees it, coarse sampling may not.
        assert!(!maze_segment_free([0.35, 0.62], [0.42, 0.55], &obs));
        assert!(!maze_point_free([1.01, 0.5], &[]));
    }

    #[test]
    fn random_obstacles_obey_the_rules() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let r = Rect::random_obstacle(&mut rng);
            assert!(r.x0 >= 0.0 && r.x1 <= 1.0 && r.y0 >= 0.0 && r.y1 <= 1.0);
            assert!(r.x1 - r.x0 >= MAZE_MIN_SIDE && r.y1 - r.y0 >= MAZE_MIN_SIDE);
            assert!(r.x1 - r.x0 <= MAZE_CORNER_SPREAD && r.y1 - r.y0 <= MAZE_CORNER_SPREAD);
        }
    }
}
