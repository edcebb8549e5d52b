//! Tests of protocol problem validation and solving.

use super::*;
use l2e_core::config::RunConfig;

static RUN: std::sync::LazyLock<RunConfig> =
    std::sync::LazyLock::new(|| RunConfig::default_for(Scenario::PushBasic));

fn config() -> PlanDefaults<'static> {
    PlanDefaults {
        run: &RUN,
        max_plan_len: crate::DEFAULT_MAX_PLAN_LEN,
    }
}

pub(crate) fn push(scenario: pb::Scenario, box_xy: [f32; 2], goal: [f32; 2]) -> pb::PlanProblem {
    pb::PlanProblem {
        scenario: scenario as i32,
        problem: Some(Problem::Push(pb::PushProblem {
            finger_x: 0.0,
            finger_y: 0.0,
            finger_z: 0.14,
            box_x: box_xy[0],
            box_y: box_xy[1],
            box_z: 0.65,
            goal_x: goal[0],
            goal_y: goal[1],
        })),
        length: 0,
        intermediate_keyframes: 0,
        seed: 1,
    }
}

fn maze(start: [f32; 2], goal: [f32; 2], obstacles: Vec<pb::Rect>) -> pb::PlanProblem {
    pb::PlanProblem {
        scenario: pb::Scenario::Maze as i32,
        problem: Some(Problem::Maze(pb::MazeProblem {
            start_x: start[0],
            start_y: start[1],
            goal_x: goal[0],
            goal_y: goal[1],
            obstacles,
        })),
        length: 0,
        intermediate_keyframes: 0,
        seed: 1,
    }
}

fn rect(x0: f32, y0: f32, x1: f32, y1: f32) -> pb::Rect {
    pb::Rect { x0, y0, x1, y1 }
}

fn error(p: &pb::PlanProblem) -> String {
    match Task::from_proto(p, &config()) {
        Err(e @ Error::InvalidArgument { .. }) => e.to_string(),
        other => panic!("expected an invalid argument, got {other:?}"),
    }
}

fn with_push(mut p: pb::PlanProblem, f: impl FnOnce(&mut pb::PushProblem)) -> pb::PlanProblem {
    if let Some(Problem::Push(q)) = &mut p.problem {
        f(q);
    }
    p
}

#[test]
fn defaults_fill_length_and_keyframes() {
    let c = config();
    let t = Task::from_proto(&push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, 0.0]), &c).unwrap();
    assert_eq!((t.scenario, t.len, t.seed), (Scenario::PushBasic, 50, 1));
    assert!(matches!(t.job, Job::Push { keyframes: 0, .. }));
    let t = Task::from_proto(
        &push(pb::Scenario::PushObstacle, [0.5, -0.5], [-0.5, -1.0]),
        &c,
    )
    .unwrap();
    assert_eq!(t.len, 100);
    assert!(matches!(t.job, Job::Push { keyframes: 1, .. }));
    let t = Task::from_proto(&maze([0.1, 0.1], [0.9, 0.9], vec![]), &c).unwrap();
    assert_eq!(t.len, 20);
    let mut p = push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, 0.0]);
    p.length = 7;
    p.intermediate_keyframes = 2;
    let t = Task::from_proto(&p, &c).unwrap();
    assert_eq!(t.len, 7);
    assert!(matches!(t.job, Job::Push { keyframes: 2, .. }));
    // A box z of 0 (unset) means the box rests on the table.
    let p = with_push(push(pb::Scenario::PushBasic, [0.5, 0.5], [0.0, 0.0]), |q| {
        q.box_z = 0.0
    });
    let Job::Push { problem, .. } = Task::from_proto(&p, &c).unwrap().job else {
        panic!()
    };
    assert_eq!(problem.box_z, 0.65);
}

#[test]
fn bad_problems_name_the_field() {
    let ok = push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, 0.0]);
    let e = error(&with_push(ok.clone(), |q| q.finger_x = f32::NAN));
    assert_eq!(e, "push.finger_x: not a finite number");
    let e = error(&with_push(ok.clone(), |q| q.goal_y = f32::NEG_INFINITY));
    assert_eq!(e, "push.goal_y: not a finite number");
    assert!(
        error(&with_push(ok.clone(), |q| q.finger_y = 1.7))
            .starts_with("push.finger_y: 1.7 is off the table")
    );
    assert!(error(&with_push(ok.clone(), |q| q.finger_z = 1.2)).starts_with("push.finger_z:"));
    assert!(error(&with_push(ok.clone(), |q| q.box_x = -1.6)).starts_with("push.box_x:"));
    assert!(error(&with_push(ok.clone(), |q| q.box_z = 0.9)).starts_with("push.box_z:"));
    let mut p = ok.clone();
    p.length = 1;
    assert!(error(&p).starts_with("length: must be >= 2"));
    p.length = 10_001;
    assert!(error(&p).starts_with("length: 10001 exceeds"));
    let mut p = ok.clone();
    p.intermediate_keyframes = 17;
    assert!(error(&p).starts_with("intermediate_keyframes:"));
    let mut p = ok.clone();
    p.scenario = 0;
    assert!(error(&p).starts_with("scenario: unspecified"));
    p.scenario = 9;
    assert!(error(&p).starts_with("scenario: unknown value 9"));
    let mut p = ok.clone();
    p.problem = None;
    assert!(error(&p).starts_with("problem: missing"));
    let mut p = ok.clone();
    p.scenario = pb::Scenario::Maze as i32;
    assert_eq!(
        error(&p),
        "problem: a push problem does not fit scenario maze"
    );
    let mut p = maze([0.1, 0.1], [0.9, 0.9], vec![]);
    p.scenario = pb::Scenario::PushObstacle as i32;
    assert_eq!(
        error(&p),
        "problem: a maze problem does not fit scenario push-obstacle"
    );
    // Obstacle pushing: infeasible starts.
    let e = error(&push(pb::Scenario::PushObstacle, [0.0, 0.0], [1.0, -1.0]));
    assert!(e.starts_with("push.box: the box keeps"), "{e}");
    let e = error(&push(pb::Scenario::PushObstacle, [1.0, -1.0], [0.0, 0.3]));
    assert!(e.starts_with("push.goal:"), "{e}");
    // The same start is fine without the bar.
    assert!(
        Task::from_proto(
            &push(pb::Scenario::PushBasic, [0.0, 0.0], [1.0, -1.0]),
            &config()
        )
        .is_ok()
    );
}

#[test]
fn bad_maze_problems_name_the_field() {
    let obstacle = vec![rect(0.6, 0.6, 0.4, 0.4)];
    let e = error(&maze([0.5, 0.5], [0.9, 0.9], obstacle.clone()));
    assert!(
        e.starts_with("maze.start: (0.5, 0.5) is inside obstacle 0"),
        "{e}"
    );
    let e = error(&maze([0.1, 0.1], [0.45, 0.55], obstacle.clone()));
    assert!(e.starts_with("maze.goal:"), "{e}");
    let e = error(&maze([-0.1, 0.1], [0.9, 0.9], obstacle.clone()));
    assert!(
        e.starts_with("maze.start_x: -0.1 is outside the maze world"),
        "{e}"
    );
    let e = error(&maze(
        [0.1, 0.1],
        [0.9, 0.9],
        vec![rect(0.1, 0.2, f32::NAN, 0.3)],
    ));
    assert_eq!(e, "maze.obstacles[0].x1: not a finite number");
    let mut p = maze([0.1, 0.1], [0.9, 0.9], obstacle);
    p.intermediate_keyframes = 1;
    assert!(error(&p).starts_with("intermediate_keyframes: must be 0 for the maze"));
}

#[test]
fn solved_plans_carry_encoding_and_keyframes() {
    let c = config();
    let t = Task::from_proto(&push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, 0.0]), &c).unwrap();
    let p = t.solve(&c).unwrap();
    assert_eq!((p.length, p.dim, p.states.len()), (50, 6, 300));
    assert_eq!(p.encoding, vec![0.5, 0.5, -0.5, 0.0]);
    assert_eq!(p.keyframes, vec![0.5, 0.5, -0.5, 0.5, -0.5, 0.0]);
    assert!(p.validate().is_ok());

    let t = Task::from_proto(
        &push(pb::Scenario::PushObstacle, [0.5, -0.5], [-0.5, -1.0]),
        &c,
    )
    .unwrap();
    let p = t.solve(&c).unwrap();
    assert_eq!((p.length, p.dim), (100, 6));
    assert_eq!(p.keyframes.len(), 2 * 4);
    // box start, goal, then the intermediate keyframe
    assert_eq!(&p.encoding[..4], &[0.5, -0.5, -0.5, -1.0]);
    assert_eq!(&p.encoding[4..], &p.keyframes[2..4]);

    let t = Task::from_proto(
        &maze([0.1, 0.1], [0.9, 0.9], vec![rect(0.3, 0.3, 0.6, 0.6)]),
        &c,
    )
    .unwrap();
    let p = t.solve(&c).unwrap();
    assert_eq!((p.length, p.dim), (20, 2));
    assert_eq!(p.encoding, p.states);
    assert!(p.keyframes.is_empty());
    assert_eq!(t.solve(&c).unwrap(), p, "same task, same plan");
}
