//! Tests of the RRT* maze planner (reference 4.3).

use super::*;
use crate::testutil::{assert_equal_arc_spacing, dist as dist_n};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn random_problem(seed: u64) -> MazeProblem {
    crate::sample::random_maze_problem(&mut rng(seed ^ 0x5eed))
}

fn check_plan(p: &MazeProblem, m: &MazePlan, len: usize) {
    let s = m.plan.as_slice();
    assert_eq!(m.plan.len(), len);
    assert_eq!(m.plan.dim(), 2);
    assert_eq!(m.plan.first(), &p.start);
    assert_eq!(m.plan.last(), &p.goal);
    assert_eq!(m.path[0], p.start);
    assert_eq!(m.path[m.path.len() - 1], p.goal);
    // The tree path is free at 0.05 resolution and exactly; the states lie on it.
    for w in m.path.windows(2) {
        assert!(
            maze_segment_free_sampled(w[0], w[1], &p.obstacles, 0.05),
            "{w:?}"
        );
        assert!(maze_segment_free(w[0], w[1], &p.obstacles), "{w:?}");
    }
    for st in s.chunks(2) {
        assert!(maze_point_free([st[0], st[1]], &p.obstacles), "{st:?}");
    }
    // Tree edges are at most one step (0.1), the goal edge at most the goal radius (0.1).
    for (k, w) in m.path.windows(2).enumerate() {
        assert!(dist(w[0], w[1]) <= 0.1 + 1e-6, "edge {k} of {:?}", m.path);
    }
    let poly: Vec<&[f32]> = m.path.iter().map(|p| p.as_slice()).collect();
    assert_equal_arc_spacing(s, 2, &poly, 1e-5);
}

#[test]
fn open_world_plan() {
    let p = MazeProblem {
        start: [0.1, 0.2],
        goal: [0.8, 0.7],
        obstacles: vec![],
    };
    let m = plan(&p, 20, &mut rng(0)).unwrap();
    check_plan(&p, &m, 20);
    // Far from the straight line it is not.
    let straight = dist(p.start, p.goal);
    let length: f32 = m.path.windows(2).map(|w| dist(w[0], w[1])).sum();
    assert!(length < 1.5 * straight, "{length} vs {straight}");
}

#[test]
fn random_mazes_give_collision_free_equally_spaced_plans() {
    let mut ok = 0;
    let total = 200;
    for seed in 0..total {
        let p = random_problem(seed);
        match plan(&p, 20, &mut rng(seed)) {
            Ok(m) => {
                check_plan(&p, &m, 20);
                ok += 1;
            }
            Err(Error::NoPath { iterations: 500 }) => {}
            Err(e) => panic!("seed {seed}: {e}"),
        }
    }
    // The published planner finds a path in about 92 % of random mazes.
    assert!(ok * 100 >= total * 85, "only {ok} of {total} mazes planned");
}

#[test]
fn vertices_stay_in_the_published_sampling_box() {
    for seed in 0..50 {
        let p = random_problem(seed);
        let Ok(m) = plan(&p, 20, &mut rng(seed)) else {
            continue;
        };
        for axis in 0..2 {
            let d = p.goal[axis] - p.start[axis];
            let (a, b) = (p.start[axis] - d / 2.0, p.start[axis] + 1.5 * d);
            let (lo, hi) = (a.min(b) - 1e-6, a.max(b) + 1e-6);
            for v in &m.path {
                assert!(
                    v[axis] >= lo && v[axis] <= hi,
                    "{v:?} outside [{lo}, {hi}] on axis {axis}"
                );
            }
        }
    }
}

#[test]
fn deterministic_under_a_seed() {
    let p = random_problem(3);
    let a = plan(&p, 20, &mut rng(11));
    let b = plan(&p, 20, &mut rng(11));
    assert_eq!(a.ok(), b.ok());
    let p = MazeProblem {
        start: [0.1, 0.1],
        goal: [0.9, 0.9],
        obstacles: vec![Rect::from_corners([0.3, 0.3], [0.6, 0.6])],
    };
    let a = plan(&p, 20, &mut rng(1)).unwrap();
    assert_eq!(a, plan(&p, 20, &mut rng(1)).unwrap());
    assert_ne!(a.path, plan(&p, 20, &mut rng(2)).unwrap().path);
}

#[test]
fn enclosed_goal_has_no_path() {
    // Four walls around the goal at (0.8, 0.8).
    let walls = vec![
        Rect::from_corners([0.6, 0.6], [1.0, 0.65]),
        Rect::from_corners([0.6, 0.95], [1.0, 1.0]),
        Rect::from_corners([0.6, 0.6], [0.65, 1.0]),
        Rect::from_corners([0.95, 0.6], [1.0, 1.0]),
    ];
    let p = MazeProblem {
        start: [0.1, 0.1],
        goal: [0.8, 0.8],
        obstacles: walls,
    };
    let e = plan(&p, 20, &mut rng(0)).unwrap_err();
    assert!(matches!(e, Error::NoPath { iterations: 500 }), "{e}");
    assert!(e.to_string().contains("draw a new episode"));
}

#[test]
fn start_and_goal_must_be_free_and_in_the_world() {
    let obstacles = vec![Rect::from_corners([0.4, 0.4], [0.6, 0.6])];
    let field = |start: [f32; 2], goal: [f32; 2], obstacles: Vec<Rect>| match plan(
        &MazeProblem {
            start,
            goal,
            obstacles,
        },
        20,
        &mut rng(0),
    ) {
        Err(Error::InvalidArgument { field, reason }) => format!("{field}: {reason}"),
        other => panic!("expected an invalid argument, got {other:?}"),
    };
    let e = field([0.5, 0.5], [0.9, 0.9], obstacles.clone());
    assert!(
        e.starts_with("start: (0.5, 0.5) is inside obstacle 0"),
        "{e}"
    );
    let e = field([0.1, 0.1], [0.45, 0.6], obstacles.clone());
    assert!(e.starts_with("goal:"), "{e}");
    let e = field([0.1, 1.2], [0.9, 0.9], obstacles.clone());
    assert!(e.starts_with("start_y: 1.2 is outside"), "{e}");
    let e = field([0.1, 0.1], [f32::NAN, 0.9], obstacles.clone());
    assert_eq!(e, "goal_x: not a finite number");
    let bad = vec![Rect {
        x0: 0.1,
        y0: f32::INFINITY,
        x1: 0.2,
        y1: 0.3,
    }];
    assert_eq!(
        field([0.1, 0.1], [0.9, 0.9], bad),
        "obstacles[0].y0: not a finite number"
    );
    let many = vec![Rect::from_corners([0.0, 0.0], [0.01, 0.01]); MAX_OBSTACLES + 1];
    assert!(field([0.5, 0.5], [0.9, 0.9], many).starts_with("obstacles:"));
    let p = MazeProblem {
        start: [0.1, 0.1],
        goal: [0.9, 0.9],
        obstacles,
    };
    let e = plan(&p, 1, &mut rng(0)).unwrap_err();
    assert!(e.to_string().starts_with("length:"), "{e}");
}

#[test]
fn start_equal_to_goal() {
    let p = MazeProblem {
        start: [0.3, 0.3],
        goal: [0.3, 0.3],
        obstacles: vec![],
    };
    let m = plan(&p, 20, &mut rng(0)).unwrap();
    assert!(m.plan.as_slice().chunks(2).all(|s| s == [0.3, 0.3]));
    assert_eq!(dist_n(m.plan.first(), m.plan.last()), 0.0);
}
