//! Tests of the Manhattan planner against every rule of reference section 5.

use super::*;
use crate::testutil::assert_equal_arc_spacing;
use l2e_core::geometry::FINGER_Z_NOMINAL;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const F: [f32; 3] = [0.0, 0.0, FINGER_Z_NOMINAL];

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn close(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
}

fn polyline(w: &[[f32; 6]]) -> Vec<&[f32]> {
    w.iter().map(|p| p.as_slice()).collect()
}

#[test]
fn constants_are_the_reference_ones() {
    assert!((PUSH_OFFSET - 0.26).abs() < 1e-6);
    assert!((PUSH_OFFSET + STEP_BACK - 0.46).abs() < 1e-6);
    assert_eq!(LIFT, 0.4);
}

#[test]
fn basic_waypoints_in_order() {
    let p = PushProblem::new(F, [0.5, -0.3], [-0.7, 0.4]);
    let m = plan(&p, 50, 0, false, &mut rng(0)).unwrap();
    // |dx| = 1.2 > |dy| = 0.7: first push along x to the corner (-0.7, -0.3).
    assert_eq!(m.keyframes, vec![[0.5, -0.3], [-0.7, -0.3], [-0.7, 0.4]]);
    let (z, up, bz) = (0.14, 0.54, 0.65);
    let want: [[f32; 6]; 10] = [
        [0.0, 0.0, z, 0.5, -0.3, bz],     // (f, b)
        [0.0, 0.0, up, 0.5, -0.3, bz],    // f raised by 0.4
        [0.76, -0.3, up, 0.5, -0.3, bz],  // behind b (push -x), raised
        [0.76, -0.3, z, 0.5, -0.3, bz],   // lowered
        [-0.44, -0.3, z, -0.7, -0.3, bz], // push to the corner
        [-0.24, -0.3, z, -0.7, -0.3, bz], // step back to 0.46
        [-0.24, -0.3, up, -0.7, -0.3, bz],
        [-0.7, -0.56, up, -0.7, -0.3, bz], // behind the corner (push +y), raised
        [-0.7, -0.56, z, -0.7, -0.3, bz],
        [-0.7, 0.14, z, -0.7, 0.4, bz], // the last push: no step back
    ];
    assert_eq!(m.waypoints.len(), want.len(), "{:?}", m.waypoints);
    for (k, (w, e)) in m.waypoints.iter().zip(&want).enumerate() {
        assert!(close(w, e), "waypoint {k}: {w:?} != {e:?}");
    }
    assert!(m.plan.keyframes().is_empty());
    assert_eq!(m.plan.len(), 50);
    assert_eq!(m.plan.dim(), 6);
}

#[test]
fn first_push_runs_along_the_longer_axis() {
    // |dy| = 1.5 > |dx| = 0.2: the corner takes g's y and b's x.
    let p = PushProblem::new(F, [0.3, -0.8], [0.5, 0.7]);
    let kf = box_keyframes(&p, 0, &mut rng(0));
    assert_eq!(kf, vec![[0.3, -0.8], [0.3, 0.7], [0.5, 0.7]]);
    let p = PushProblem::new(F, [0.3, -0.8], [-0.9, -0.7]);
    let kf = box_keyframes(&p, 0, &mut rng(0));
    assert_eq!(kf, vec![[0.3, -0.8], [-0.9, -0.8], [-0.9, -0.7]]);
}

#[test]
fn zero_length_pushes_are_skipped() {
    // Goal straight along x: the corner is the goal, so the push from the
    // corner has zero length and the push into it is the last one.
    let p = PushProblem::new(F, [0.5, 0.0], [-0.5, 0.0]);
    let m = plan(&p, 20, 0, false, &mut rng(0)).unwrap();
    assert_eq!(m.waypoints.len(), 2 + 3);
    let last = m.waypoints[4];
    assert!(
        close(&last, &[-0.24, 0.0, 0.14, -0.5, 0.0, 0.65]),
        "{last:?}"
    );
}

#[test]
fn intermediate_keyframe_rules() {
    let p = PushProblem::new(F, [0.4, -0.9], [-0.8, 1.0]);
    for seed in 0..200 {
        let kf = box_keyframes(&p, 1, &mut rng(seed));
        assert_eq!(kf.len(), 4);
        let (b, k, c, g) = (kf[0], kf[1], kf[2], kf[3]);
        assert_eq!(kf[0], p.box_xy);
        assert_eq!(g, p.goal);
        assert!(k.iter().all(|v| v.abs() <= BOX_SAMPLE_RANGE));
        // k copies exactly one coordinate of b; the push b -> k runs along the other.
        let moved = if k[0] == b[0] { 1 } else { 0 };
        assert_eq!(k[1 - moved], b[1 - moved], "{kf:?}");
        // c keeps k on that axis (so k -> c is perpendicular) and takes g's other coordinate.
        assert_eq!(c[moved], k[moved], "{kf:?}");
        assert_eq!(c[1 - moved], g[1 - moved], "{kf:?}");
    }
    // Both coins come up.
    let axes: std::collections::HashSet<bool> = (0..50)
        .map(|s| box_keyframes(&p, 1, &mut rng(s))[1][0] == p.box_xy[0])
        .collect();
    assert_eq!(axes.len(), 2);
}

#[test]
fn obstacle_plans_never_touch_the_bar() {
    let mut draw = rng(99);
    let mut planned = 0;
    for seed in 0..300u64 {
        let b = [draw.random_range(-1.3..1.3), draw.random_range(-1.3..1.3)];
        let g = [draw.random_range(-1.3..1.3), draw.random_range(-1.3..1.3)];
        let p = PushProblem::new(F, b, g);
        if p.validate(true).is_err() {
            continue;
        }
        let m = plan(&p, 100, 1, true, &mut rng(seed)).unwrap();
        assert!(clear_of_bar(m.plan.as_slice()), "seed {seed}");
        for s in m.plan.as_slice().chunks(6) {
            assert!(!finger_touches_bar([s[0], s[1], s[2]]));
            assert!(!box_touches_bar([s[3], s[4]]));
        }
        assert_eq!(m.plan.len(), 100);
        assert_eq!(m.plan.keyframes(), &m.keyframes[1..2]);
        assert_eq!(m.plan.scenario(), Scenario::PushObstacle);
        planned += 1;
    }
    assert!(planned > 100, "only {planned} feasible starts");
}

#[test]
fn a_fixed_plan_through_the_bar_is_an_error() {
    // Without an intermediate keyframe the box goes straight through the bar.
    let p = PushProblem::new([1.0, -1.0, 0.14], [0.0, -0.6], [0.0, 1.0]);
    let e = plan(&p, 100, 0, true, &mut rng(0)).unwrap_err();
    assert!(matches!(e, Error::NoClearPlan { tries: 1 }), "{e}");
    // The basic scenario has no bar.
    assert!(plan(&p, 100, 0, false, &mut rng(0)).is_ok());
}

#[test]
fn deterministic_under_a_seed() {
    let p = PushProblem::new(F, [0.9, -0.9], [-1.0, 1.1]);
    let a = plan(&p, 100, 1, true, &mut rng(7)).unwrap();
    let b = plan(&p, 100, 1, true, &mut rng(7)).unwrap();
    assert_eq!(a, b);
    let others: Vec<_> = (8..12)
        .map(|s| plan(&p, 100, 1, true, &mut rng(s)).unwrap().keyframes)
        .collect();
    assert!(others.iter().any(|k| *k != a.keyframes));
}

#[test]
fn invalid_problems_name_the_field() {
    let ok = PushProblem::new(F, [0.5, -0.5], [-0.5, -0.5]);
    let field = |p: PushProblem, obstacle: bool| match p.validate(obstacle) {
        Err(Error::InvalidArgument { field, .. }) => field,
        other => panic!("expected an invalid argument, got {other:?}"),
    };
    assert!(ok.validate(false).is_ok());
    assert_eq!(
        field(
            PushProblem {
                finger: [f32::NAN, 0.0, 0.14],
                ..ok
            },
            false
        ),
        "finger_x"
    );
    assert_eq!(
        field(
            PushProblem {
                goal: [0.0, f32::INFINITY],
                ..ok
            },
            false
        ),
        "goal_y"
    );
    assert_eq!(
        field(
            PushProblem {
                finger: [0.0, -1.7, 0.14],
                ..ok
            },
            false
        ),
        "finger_y"
    );
    assert_eq!(
        field(
            PushProblem {
                finger: [0.0, 0.0, 0.08],
                ..ok
            },
            false
        ),
        "finger_z"
    );
    assert_eq!(
        field(
            PushProblem {
                finger: [0.0, 0.0, 1.0],
                ..ok
            },
            false
        ),
        "finger_z"
    );
    assert_eq!(
        field(
            PushProblem {
                box_xy: [1.51, 0.0],
                ..ok
            },
            false
        ),
        "box_x"
    );
    assert_eq!(
        field(
            PushProblem {
                goal: [0.0, -1.6],
                ..ok
            },
            false
        ),
        "goal_y"
    );
    assert_eq!(field(PushProblem { box_z: 0.0, ..ok }, false), "box_z");
    // Obstacle pushing: the start must be feasible.
    assert_eq!(
        field(
            PushProblem {
                box_xy: [0.0, -0.2],
                ..ok
            },
            true
        ),
        "box"
    );
    assert_eq!(
        field(
            PushProblem {
                finger: [0.0, 0.2, 0.14],
                ..ok
            },
            true
        ),
        "finger"
    );
    assert_eq!(
        field(
            PushProblem {
                goal: [0.3, 0.3],
                ..ok
            },
            true
        ),
        "goal"
    );
    assert!(
        PushProblem {
            box_xy: [0.0, -0.2],
            ..ok
        }
        .validate(false)
        .is_ok()
    );
    let e = plan(&ok, 1, 0, false, &mut rng(0)).unwrap_err();
    assert!(e.to_string().starts_with("length: must be >= 2"), "{e}");
}

fn problem() -> impl Strategy<Value = (PushProblem, u64)> {
    let xy = || (-1.3f32..1.3, -1.3f32..1.3).prop_map(|(x, y)| [x, y]);
    (
        (-1.0f32..1.0, -1.0f32..1.0, 0.1f32..0.5),
        xy(),
        xy(),
        any::<u64>(),
    )
        .prop_map(|((fx, fy, fz), b, g, seed)| (PushProblem::new([fx, fy, fz], b, g), seed))
}

/// Checks the block structure of the waypoints: start, lift, then per push
/// (raised behind A, lowered, pushed to B) and a step back except after the last.
fn check_waypoints(p: &PushProblem, kf: &[[f32; 2]], w: &[[f32; 6]]) {
    let f = p.finger;
    let (z, up) = (f[2], f[2] + LIFT);
    assert!(close(&w[0], &[f[0], f[1], z, kf[0][0], kf[0][1], p.box_z]));
    assert!(close(&w[1], &[f[0], f[1], up, kf[0][0], kf[0][1], p.box_z]));
    let pushes: Vec<_> = kf.windows(2).filter(|k| k[0] != k[1]).collect();
    let mut i = 2;
    for (n, k) in pushes.iter().enumerate() {
        let (a, b) = (k[0], k[1]);
        let axis = if a[0] != b[0] { 0 } else { 1 };
        let dir = (b[axis] - a[axis]).signum();
        let offset = |wp: &[f32; 6]| {
            // finger minus box on the push axis, and on the other axis
            (wp[axis] - wp[3 + axis], wp[1 - axis] - wp[3 + 1 - axis])
        };
        let expect = |wp: &[f32; 6], bx: [f32; 2], h: f32, fz: f32| {
            assert!(close(&wp[3..5], &bx), "box {wp:?} != {bx:?}");
            let (along, across) = offset(wp);
            assert!(
                (along + dir * h).abs() < 1e-5,
                "offset {along} != {}",
                -dir * h
            );
            assert!(across.abs() < 1e-6);
            assert!((wp[2] - fz).abs() < 1e-6);
        };
        expect(&w[i], a, PUSH_OFFSET, up);
        expect(&w[i + 1], a, PUSH_OFFSET, z);
        expect(&w[i + 2], b, PUSH_OFFSET, z);
        i += 3;
        if n + 1 < pushes.len() {
            expect(&w[i], b, PUSH_OFFSET + STEP_BACK, z);
            expect(&w[i + 1], b, PUSH_OFFSET + STEP_BACK, up);
            i += 2;
        }
    }
    assert_eq!(i, w.len());
}

proptest! {
    // Obstacle pushing rejects infeasible starts (about a third of the draws).
    #![proptest_config(ProptestConfig { max_global_rejects: 1 << 20, ..ProptestConfig::with_cases(256) })]

    #[test]
    fn basic_plans_follow_the_rules((p, seed) in problem(), len in 2usize..120) {
        let m = plan(&p, len, 0, false, &mut rng(seed)).unwrap();
        check_waypoints(&p, &m.keyframes, &m.waypoints);
        let s = m.plan.as_slice();
        prop_assert_eq!(m.plan.len(), len);
        // First state = start, last box position = goal.
        prop_assert_eq!(&s[0..6], &[p.finger[0], p.finger[1], p.finger[2], p.box_xy[0], p.box_xy[1], p.box_z]);
        prop_assert_eq!(&m.plan.last()[3..5], &p.goal);
        assert_equal_arc_spacing(s, 6, &polyline(&m.waypoints), 1e-4);
    }

    #[test]
    fn obstacle_plans_follow_the_rules((p, seed) in problem()) {
        prop_assume!(p.validate(true).is_ok());
        let m = plan(&p, 100, 1, true, &mut rng(seed)).unwrap();
        check_waypoints(&p, &m.keyframes, &m.waypoints);
        prop_assert!(clear_of_bar(m.plan.as_slice()));
        prop_assert_eq!(&m.plan.last()[3..5], &p.goal);
        assert_equal_arc_spacing(m.plan.as_slice(), 6, &polyline(&m.waypoints), 1e-4);
    }
}
