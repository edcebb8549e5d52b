//! Soundness of the pushing physics: a box at rest stays put, a pushed box slides in the push direction and stays flat, stops when the finger stops, and never sinks.

use l2e_actor::{Env, PushConfig, PushEnv};
use l2e_core::Scenario;
use l2e_core::geometry::{BOX_REST_Z, FINGER_Z_NOMINAL};

fn quiet(obstacle: bool) -> PushEnv {
    PushEnv::new(PushConfig {
        obstacle,
        action_noise: 0.0,
        drift: false,
        clip_before_perturb: false,
        random_finger_start: false,
    })
    .unwrap()
}

/// Roll and pitch (radians) of a quaternion (w, x, y, z): the tilt of the box's z axis.
fn tilt(q: [f32; 4]) -> f32 {
    let [_w, x, y, _z] = q;
    // z component of the rotated z axis.
    let zz = 1.0 - 2.0 * (x * x + y * y);
    zz.clamp(-1.0, 1.0).acos()
}

fn speed(env: &PushEnv) -> (f32, f32) {
    let (v, w) = env.box_velocity();
    let n = |a: [f32; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    (n(v), n(w))
}

#[test]
fn box_at_rest_stays_put_with_the_finger_nearby() {
    for shortcut in [false, true] {
        let mut env = quiet(false);
        env.set_shortcut(shortcut);
        // Finger 0.03 from the box's -x face: inside the shortcut margin, so every
        // sub-step is simulated.
        env.reset_to(
            1,
            [0.3 - 0.2 - 0.06 - 0.03, -0.4, FINGER_Z_NOMINAL],
            [0.3, -0.4],
            [1.0, 1.0],
        )
        .unwrap();
        let mut min_z = f32::INFINITY;
        let mut max_z = f32::NEG_INFINITY;
        for _ in 0..250 {
            env.step(&[0.0, 0.0, 0.0]);
            let (p, q) = env.box_pose();
            min_z = min_z.min(p[2]);
            max_z = max_z.max(p[2]);
            assert!(
                (p[0] - 0.3).abs() < 1e-3 && (p[1] + 0.4).abs() < 1e-3,
                "box drifted to {p:?}"
            );
            assert!(tilt(q) < 1e-3, "box tilted: {q:?}");
            assert!((q[0].abs() - 1.0).abs() < 1e-4, "box turned: {q:?}");
        }
        assert!(
            min_z > BOX_REST_Z - 0.005 && max_z < BOX_REST_Z + 0.005,
            "box z in [{min_z}, {max_z}]"
        );
        assert!(env.box_sleeping(), "a box at rest falls asleep");
        if !shortcut {
            assert_eq!(env.stats().skipped_substeps, 0);
        }
    }
}

/// Finger behind the box (-x side) at nominal height, pushing +x by 0.1 per step.
fn push_x(env: &mut PushEnv, steps: usize) -> ([f32; 3], [f32; 3], f32, f32) {
    let box0 = [-0.5, 0.3];
    env.reset_to(
        2,
        [box0[0] - 0.2 - 0.06 - 0.01, box0[1], FINGER_Z_NOMINAL],
        box0,
        [1.0, 1.0],
    )
    .unwrap();
    // Let the box settle and fall asleep first.
    for _ in 0..3 {
        env.step(&[0.0; 3]);
    }
    let (start, _) = env.box_pose();
    let mut max_tilt = 0.0f32;
    let mut min_z = f32::INFINITY;
    for _ in 0..steps {
        env.step(&[0.1, 0.0, 0.0]);
        let (p, q) = env.box_pose();
        max_tilt = max_tilt.max(tilt(q));
        min_z = min_z.min(p[2]);
    }
    let (end, _) = env.box_pose();
    (start, end, max_tilt, min_z)
}

#[test]
fn pushed_box_slides_in_the_push_direction_and_stays_flat() {
    let mut env = quiet(false);
    let (start, end, max_tilt, min_z) = push_x(&mut env, 10);
    let dx = end[0] - start[0];
    let dy = end[1] - start[1];
    // The finger moves 1.0 and starts 0.01 behind the box.
    assert!(dx > 0.8 && dx < 1.0, "box moved {dx} in x");
    assert!(dy.abs() < 0.02, "box moved {dy} in y");
    assert!(max_tilt < 0.05, "box tilted by {max_tilt} rad");
    assert!(min_z > 0.64, "box sank to {min_z}");
    let (_, q) = env.box_pose();
    assert!(q[3].abs() < 0.02, "box turned about z: {q:?}");
}

#[test]
fn box_stops_soon_after_the_finger_stops() {
    let mut env = quiet(false);
    push_x(&mut env, 6);
    let (v, _) = speed(&env);
    assert!(v > 0.1, "box is being pushed: speed {v}");
    // Move the finger back out of contact, then stand still.
    env.step(&[-0.02, 0.0, 0.0]);
    env.step(&[0.0; 3]);
    let (v, w) = speed(&env);
    assert!(v < 1e-3 && w < 1e-2, "box still moving: {v} m/s, {w} rad/s");
    let (p0, _) = env.box_pose();
    for _ in 0..5 {
        env.step(&[0.0; 3]);
    }
    let (p1, _) = env.box_pose();
    let moved = ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2)).sqrt();
    assert!(moved < 1e-3, "box crept {moved}");
    assert!(env.box_sleeping());
}

#[test]
fn box_never_sinks_when_pushed_hard_from_any_side_and_height() {
    let mut env = quiet(false);
    let dirs: [[f32; 2]; 6] = [
        [1.0, 0.0],
        [-1.0, 0.0],
        [0.0, 1.0],
        [0.0, -1.0],
        [0.7, 0.7],
        [-0.6, 0.8],
    ];
    for (k, d) in dirs.iter().enumerate() {
        for z in [0.1f32, FINGER_Z_NOMINAL, 0.2, 0.24] {
            let box0 = [-0.9 * d[0], -0.9 * d[1]];
            let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
            let f = [box0[0] - d[0] / n * 0.35, box0[1] - d[1] / n * 0.35, z];
            env.reset_to(k as u64, f, box0, [0.0, 0.0]).unwrap();
            let mut min_z = f32::INFINITY;
            let mut max_tilt = 0.0f32;
            for _ in 0..18 {
                env.step(&[0.1 * d[0] / n, 0.1 * d[1] / n, 0.0]);
                let (p, q) = env.box_pose();
                min_z = min_z.min(p[2]);
                max_tilt = max_tilt.max(tilt(q));
            }
            let (p, _) = env.box_pose();
            let progress = (p[0] - box0[0]) * d[0] / n + (p[1] - box0[1]) * d[1] / n;
            assert!(min_z > 0.64, "dir {d:?} z {z}: box sank to {min_z}");
            assert!(max_tilt < 0.1, "dir {d:?} z {z}: box tilted {max_tilt}");
            // Face-on pushes carry the box almost the whole way; oblique ones
            // let the finger slide along the face (finger friction 0.1).
            let need = if d[0] == 0.0 || d[1] == 0.0 { 1.2 } else { 0.5 };
            assert!(
                progress > need,
                "dir {d:?} z {z}: box moved only {progress}"
            );
        }
    }
}

#[test]
fn wiggling_against_the_box_keeps_it_on_the_table() {
    // Random full-size actions while the finger is driven towards the box centre.
    let mut env = PushEnv::published(Scenario::PushBasic).unwrap();
    let mut min_z = f32::INFINITY;
    for ep in 0..4u64 {
        env.reset(100 + ep);
        for t in 0..250 {
            let (p, _) = env.box_pose();
            let f = env.finger();
            let jitter = if t % 3 == 0 { 0.1 } else { -0.05 };
            let a = [
                ((p[0] - f[0]) * 2.0).clamp(-0.1, 0.1) + jitter * 0.3,
                ((p[1] - f[1]) * 2.0).clamp(-0.1, 0.1) - jitter * 0.3,
                (FINGER_Z_NOMINAL - f[2]).clamp(-0.1, 0.1) + jitter,
            ];
            env.step(&a);
            let (p, _) = env.box_pose();
            // Only while the box is fully over the table (it may be pushed off the edge).
            if p[0].abs() < 1.25 && p[1].abs() < 1.25 {
                min_z = min_z.min(p[2]);
            }
        }
    }
    assert!(min_z > 0.64, "box sank to {min_z}");
}

#[test]
fn pressing_down_squeezes_the_box_out_not_through_the_table() {
    // The kinematic finger wins any conflict (as in PhysX): pressed from above
    // off-centre, the box tips and escapes sideways and comes to rest on the table.
    let mut env = quiet(false);
    env.reset_to(3, [0.05, 0.0, 0.45], [0.0, 0.0], [1.0, 1.0])
        .unwrap();
    let mut min_z = f32::INFINITY;
    for _ in 0..6 {
        env.step(&[0.0, 0.0, -0.1]);
        min_z = min_z.min(env.box_pose().0[2]);
    }
    for _ in 0..4 {
        env.step(&[0.0; 3]);
    }
    let (p, q) = env.box_pose();
    assert!(min_z > 0.62, "box pressed into the table down to {min_z}");
    assert!((p[2] - BOX_REST_Z).abs() < 0.005, "box ends at z {}", p[2]);
    assert!(
        tilt(q) < 0.05 || tilt(q) > std::f32::consts::PI - 0.05,
        "box ends on a face: {q:?}"
    );
    assert!(speed(&env).0 < 1e-3);
}

#[test]
fn a_box_pushed_off_the_table_lands_on_the_floor() {
    let mut env = quiet(false);
    env.reset_to(4, [1.0, 0.0, FINGER_Z_NOMINAL], [1.3, 0.0], [0.0, 0.0])
        .unwrap();
    for _ in 0..7 {
        env.step(&[0.1, 0.0, 0.0]);
    }
    for _ in 0..10 {
        env.step(&[-0.1, 0.0, 0.0]);
    }
    let (p, _) = env.box_pose();
    assert!(p[0] > 1.5, "box left the table: {p:?}");
    assert!(p[2] > 0.0 && p[2] < 0.3, "box rests on the floor: {p:?}");
}
