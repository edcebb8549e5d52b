//! The crude "Manhattan" push planner (reference section 5): box keyframes, finger waypoints around axis-aligned pushes, equal arc-length densification.
//!
//! States are 6-D in the reference's coordinates: finger x, y, relative z;
//! box x, y, z (absolute; the box slides on the table, so its z stays the
//! start's throughout, 0.65 at rest).
//!
//! Decisions where the reference leaves room:
//! - a push of zero length is skipped, and "the last push" (which ends the
//!   plan without stepping back) is the last push that is not skipped;
//! - with `n = 0` and `|g - b|` equal on both axes the first push runs along x;
//! - obstacle pushing checks the L plan states (not the waypoint polyline)
//!   against the bar, as the reference does, and redraws the intermediate
//!   keyframes up to [`MAX_DRAWS`] times; with no intermediate keyframe the
//!   plan is fixed, so it is tried once.

use crate::densify::resample;
use crate::error::{Error, Result};
use l2e_core::geometry::{
    BOX_BAR_CLEARANCE, BOX_HALF_EXTENTS, BOX_REST_Z, BOX_SAMPLE_RANGE, FINGER_RADIUS,
    FINGER_XY_LIMIT, FINGER_Z_RANGE, TABLE_HALF_EXTENTS, box_bar_gap, box_touches_bar,
    finger_touches_bar,
};
use l2e_core::{Plan, Scenario};
use rand::Rng;

/// Height the finger is raised by before moving over the box (0.4).
pub const LIFT: f32 = 0.4;
/// Offset h of the finger from the box centre while pushing: box half-width plus finger radius (0.26).
pub const PUSH_OFFSET: f32 = BOX_HALF_EXTENTS[0] + FINGER_RADIUS;
/// Extra distance the finger steps back after a push that is not the last (offset h + 0.2 = 0.46).
pub const STEP_BACK: f32 = 0.2;
/// Draws of the intermediate keyframes before an obstacle-pushing problem is given up.
pub const MAX_DRAWS: usize = 1000;
/// The box centre must stay within this of the table's centre, per axis (the table's half-extent, 1.5).
pub const BOX_XY_LIMIT: f32 = TABLE_HALF_EXTENTS[0];
/// A given box z must be within this of [`BOX_REST_Z`] (the box rests on the table).
pub const BOX_Z_TOLERANCE: f32 = 0.05;

/// Start and goal of a pushing problem, in plan-state coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushProblem {
    /// Finger start x, y and relative z.
    pub finger: [f32; 3],
    /// Box start x, y.
    pub box_xy: [f32; 2],
    /// Box z (absolute), kept in every plan state; [`BOX_REST_Z`] at rest.
    pub box_z: f32,
    /// Box goal x, y.
    pub goal: [f32; 2],
}

impl PushProblem {
    /// A problem with the box at rest (z = 0.65).
    pub fn new(finger: [f32; 3], box_xy: [f32; 2], goal: [f32; 2]) -> Self {
        PushProblem {
            finger,
            box_xy,
            box_z: BOX_REST_Z,
            goal,
        }
    }

    /// Checks that every number is finite and on the table (finger |x|, |y|
    /// < 1.7 and relative z in (0.08, 1.0); box and goal in [-1.5, 1.5]; box
    /// z within 0.05 of rest) and, with `obstacle`, that the start is
    /// feasible (reference 4.2). Fields are named as in the protocol
    /// (`finger_x`, `box`, `goal`).
    pub fn validate(&self, obstacle: bool) -> Result<()> {
        let named = [
            ("finger_x", self.finger[0]),
            ("finger_y", self.finger[1]),
            ("finger_z", self.finger[2]),
            ("box_x", self.box_xy[0]),
            ("box_y", self.box_xy[1]),
            ("box_z", self.box_z),
            ("goal_x", self.goal[0]),
            ("goal_y", self.goal[1]),
        ];
        if let Some((field, _)) = named.iter().find(|(_, v)| !v.is_finite()) {
            return Err(Error::invalid(*field, "not a finite number"));
        }
        for (field, v) in &named[0..2] {
            if v.abs() >= FINGER_XY_LIMIT {
                return Err(Error::invalid(
                    *field,
                    format!("{v} is off the table (the finger needs |x|, |y| < {FINGER_XY_LIMIT})"),
                ));
            }
        }
        let (zlo, zhi) = FINGER_Z_RANGE;
        let z = self.finger[2];
        if z <= zlo || z >= zhi {
            return Err(Error::invalid(
                "finger_z",
                format!("{z} is outside the finger's relative height range ({zlo}, {zhi})"),
            ));
        }
        for (field, v) in named[3..5].iter().chain(&named[6..8]) {
            if v.abs() > BOX_XY_LIMIT {
                return Err(Error::invalid(
                    *field,
                    format!("{v} is off the table (must be in [-{BOX_XY_LIMIT}, {BOX_XY_LIMIT}])"),
                ));
            }
        }
        if (self.box_z - BOX_REST_Z).abs() > BOX_Z_TOLERANCE {
            return Err(Error::invalid(
                "box_z",
                format!(
                    "{} is not a box resting on the table (expected {BOX_REST_Z} +- {BOX_Z_TOLERANCE})",
                    self.box_z
                ),
            ));
        }
        if obstacle {
            let gap = box_bar_gap(self.box_xy);
            if gap < BOX_BAR_CLEARANCE {
                return Err(Error::invalid(
                    "box",
                    format!(
                        "the box keeps {gap:.3} from the bar, less than the {BOX_BAR_CLEARANCE} \
                         a feasible start needs"
                    ),
                ));
            }
            if finger_touches_bar(self.finger) {
                return Err(Error::invalid("finger", "the finger touches the bar"));
            }
            if box_touches_bar(self.goal) {
                return Err(Error::invalid("goal", "a box at the goal touches the bar"));
            }
        }
        Ok(())
    }
}

/// A Manhattan plan with what it was built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ManhattanPlan {
    /// The L densified states; its [`Plan::keyframes`] are the intermediate keyframes.
    pub plan: Plan,
    /// Every box keyframe: start b, the intermediate keyframes, the corner c, the goal g.
    pub keyframes: Vec<[f32; 2]>,
    /// The waypoint polyline (finger x, y, relative z; box x, y, z) before densification.
    pub waypoints: Vec<[f32; 6]>,
}

/// Plans a push of `problem` with `len >= 2` states and `keyframes`
/// intermediate box keyframes (0 basic, 1 obstacle); `obstacle` checks the
/// start against the bar and redraws the intermediate keyframes until no
/// plan state puts the finger or the box into it.
///
/// Errors: [`Error::InvalidArgument`] for a bad problem or `len < 2` (fields
/// as in [`PushProblem::validate`], `length`); [`Error::NoClearPlan`] when
/// no draw keeps clear of the bar.
pub fn plan<R: Rng + ?Sized>(
    problem: &PushProblem,
    len: usize,
    keyframes: usize,
    obstacle: bool,
    rng: &mut R,
) -> Result<ManhattanPlan> {
    problem.validate(obstacle)?;
    if len < 2 {
        return Err(Error::invalid("length", format!("must be >= 2, got {len}")));
    }
    let scenario = if obstacle {
        Scenario::PushObstacle
    } else {
        Scenario::PushBasic
    };
    let draws = if obstacle && keyframes > 0 {
        MAX_DRAWS
    } else {
        1
    };
    for _ in 0..draws {
        let kf = box_keyframes(problem, keyframes, rng);
        let waypoints = waypoints(problem, &kf);
        let states = resample(&waypoints, len);
        if obstacle && !clear_of_bar(&states) {
            continue;
        }
        let plan = Plan::new(scenario, states, 6)?.with_keyframes(kf[1..=keyframes].to_vec())?;
        return Ok(ManhattanPlan {
            plan,
            keyframes: kf,
            waypoints,
        });
    }
    Err(Error::NoClearPlan { tries: draws })
}

/// Whether no state (row-major 6-D) puts the finger or the box into the bar.
pub fn clear_of_bar(states: &[f32]) -> bool {
    states
        .chunks_exact(6)
        .all(|s| !finger_touches_bar([s[0], s[1], s[2]]) && !box_touches_bar([s[3], s[4]]))
}

/// Box keyframes b, `n` random intermediate ones, the corner c and the goal g
/// (reference 5, step 1). Consecutive keyframes differ on at most one axis.
pub fn box_keyframes<R: Rng + ?Sized>(
    problem: &PushProblem,
    n: usize,
    rng: &mut R,
) -> Vec<[f32; 2]> {
    let (b, g) = (problem.box_xy, problem.goal);
    let mut kf = Vec::with_capacity(n + 3);
    kf.push(b);
    // The axis of the push into the latest keyframe.
    let mut moved = 0;
    for _ in 0..n {
        let prev = kf[kf.len() - 1];
        let copy_x = rng.random::<bool>();
        moved = usize::from(copy_x);
        let mut k = prev;
        k[moved] = rng.random_range(-BOX_SAMPLE_RANGE..=BOX_SAMPLE_RANGE);
        kf.push(k);
    }
    let corner = if n == 0 {
        // First push along the axis where |g - b| is larger.
        let axis = if (g[0] - b[0]).abs() >= (g[1] - b[1]).abs() {
            0
        } else {
            1
        };
        let mut c = b;
        c[axis] = g[axis];
        c
    } else {
        // Perpendicular to the push into the last intermediate keyframe.
        let last = kf[n];
        let mut c = g;
        c[moved] = last[moved];
        c
    };
    kf.push(corner);
    kf.push(g);
    kf
}

/// The waypoint polyline (finger, box) of pushes through the keyframes (reference 5, step 2).
///
/// Each push runs along the first axis on which its two keyframes differ
/// ([`box_keyframes`] makes them differ on one axis only); pushes of zero
/// length are skipped.
pub fn waypoints(problem: &PushProblem, keyframes: &[[f32; 2]]) -> Vec<[f32; 6]> {
    let f = problem.finger;
    let (z, zup, bz) = (f[2], f[2] + LIFT, problem.box_z);
    let at = |finger: [f32; 2], fz: f32, bx: [f32; 2]| [finger[0], finger[1], fz, bx[0], bx[1], bz];
    let b = keyframes[0];
    let pushes: Vec<(usize, [f32; 2], [f32; 2])> = keyframes
        .windows(2)
        .filter_map(|w| {
            let (a, b) = (w[0], w[1]);
            let axis = if a[0] != b[0] {
                0
            } else if a[1] != b[1] {
                1
            } else {
                return None;
            };
            Some((axis, a, b))
        })
        .collect();
    let mut out = Vec::with_capacity(2 + 5 * pushes.len());
    out.push(at([f[0], f[1]], z, b));
    out.push(at([f[0], f[1]], zup, b));
    for (i, &(axis, a, b)) in pushes.iter().enumerate() {
        let dir = (b[axis] - a[axis]).signum();
        // The finger on the far side of `p`, `h` against the push direction.
        let behind = |p: [f32; 2], h: f32| {
            let mut q = p;
            q[axis] -= dir * h;
            q
        };
        out.push(at(behind(a, PUSH_OFFSET), zup, a));
        out.push(at(behind(a, PUSH_OFFSET), z, a));
        out.push(at(behind(b, PUSH_OFFSET), z, b));
        if i + 1 < pushes.len() {
            out.push(at(behind(b, PUSH_OFFSET + STEP_BACK), z, b));
            out.push(at(behind(b, PUSH_OFFSET + STEP_BACK), zup, b));
        }
    }
    out
}

#[cfg(test)]
#[path = "manhattan_tests.rs"]
mod tests;
