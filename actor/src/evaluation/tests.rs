use super::*;
use crate::baseline::PlanExecution;
use crate::env::{Env, EnvBatch, EpisodeStart, MazeConfig, MazeEnv};
use l2e_core::{Plan, Scenario};

/// A straight plan of `len` states from the start to the goal (open mazes only).
fn straight(start: &EpisodeStart, len: usize) -> Plan {
    let (a, b) = (start.state(), start.goal());
    let rows: Vec<Vec<f32>> = (0..len)
        .map(|k| {
            let t = k as f32 / (len - 1) as f32;
            vec![a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        })
        .collect();
    Plan::from_rows(Scenario::Maze, &rows).unwrap()
}

/// Straight plans, except that the first draw of every third episode seed
/// (by its planner seed) finds none.
fn flaky_straight(start: &EpisodeStart, planner: u64) -> std::result::Result<Plan, String> {
    if planner.is_multiple_of(3) {
        return Err(format!("no plan for planner seed {planner}"));
    }
    // states closer than the maze's tolerance (0.05), so that plan execution ends within it
    Ok(straight(start, 30))
}

fn open_maze(envs: usize) -> EnvBatch<MazeEnv> {
    let cfg = MazeConfig {
        obstacles: 0,
        ..MazeConfig::published()
    };
    EnvBatch::new((0..envs).map(|_| MazeEnv::new(cfg).unwrap()).collect()).unwrap()
}

fn run(
    envs: &mut dyn TestEnvs,
    agent: &mut dyn TestAgent,
    protocol: &TestProtocol,
) -> Result<Vec<TestEpisode>> {
    let mut plans = FnPlanner::new(flaky_straight, None);
    let reward = RewardFn::published(Scenario::Maze);
    run_test_episodes(envs, agent, &mut plans, &reward, protocol, &Stop::new())
}

const PROTOCOL: TestProtocol = TestProtocol {
    episodes: 11,
    steps: 40,
    seed: 42,
};

#[test]
fn episodes_depend_on_the_seed_and_index_alone_not_on_the_batch() {
    let mut controller = PlanExecution;
    let mut one = open_maze(1);
    let mut four = open_maze(4);
    let a = run(
        &mut one,
        &mut ControllerAgent::new(&mut controller),
        &PROTOCOL,
    )
    .unwrap();
    let b = run(
        &mut four,
        &mut ControllerAgent::new(&mut controller),
        &PROTOCOL,
    )
    .unwrap();
    assert_eq!(a, b);
    assert_eq!(a.len(), PROTOCOL.episodes);
    assert!(a.iter().enumerate().all(|(i, e)| e.index == i
        && e.seed == episode_seed(PROTOCOL.seed, i)
        && e.steps >= 1
        && e.steps <= PROTOCOL.steps));
    // plan execution on straight plans in an open maze reaches most goals, and ends there
    let reached = a.iter().filter(|e| e.success).count();
    assert!(reached >= 8, "{reached} of {}", a.len());
    for e in a.iter().filter(|e| e.success) {
        assert!(e.progress.final_distance < 0.05, "{e:?}");
        assert_eq!(e.progress.plan_progress, 1.0, "{e:?}");
        assert!(e.episode_return > 0.0);
    }
    // another seed draws other episodes
    let other = run(
        &mut one,
        &mut ControllerAgent::new(&mut controller),
        &TestProtocol {
            seed: 43,
            ..PROTOCOL
        },
    )
    .unwrap();
    assert_ne!(other[0].seed, a[0].seed);
    assert_ne!(other[0].progress, a[0].progress);
}

#[test]
fn starts_without_a_plan_are_redrawn_as_the_python_environments_redraw_them() {
    let mut controller = PlanExecution;
    let eps = run(
        &mut open_maze(3),
        &mut ControllerAgent::new(&mut controller),
        &PROTOCOL,
    )
    .unwrap();
    let mut redrawn = 0;
    for e in &eps {
        // the draws the protocol makes: planner seeds planner_seed(seed, r), env seeds redrawn in turn
        let mut env_seed = e.seed;
        let mut draws = 1;
        while planner_seed(e.seed, draws - 1).is_multiple_of(3) {
            env_seed = redraw_seed(env_seed);
            draws += 1;
        }
        assert_eq!((e.env_seed, e.draws), (env_seed, draws), "{e:?}");
        redrawn += usize::from(draws > 1);
    }
    assert!(redrawn > 0, "no episode of {} was redrawn", eps.len());
    let report = EvalReport::of(PROTOCOL.seed, eps).unwrap();
    assert_eq!(
        report.redraws(),
        report
            .test_episodes
            .iter()
            .map(|e| e.draws - 1)
            .sum::<u64>()
    );
}

#[test]
fn random_actions_come_from_the_episode_seed() {
    let a = run(&mut open_maze(1), &mut RandomAgent::new(), &PROTOCOL).unwrap();
    let b = run(&mut open_maze(5), &mut RandomAgent::new(), &PROTOCOL).unwrap();
    assert_eq!(a, b);
    assert!(a.iter().any(|e| e.progress.box_displacement != 0.0));
}

/// Stands still (its observation the start, its action zero).
struct StandStill;

impl TestAgent for StandStill {
    fn begin(&mut self, _slot: usize, _episode: &PlannedEpisode, _seed: u64) {}

    fn act(&mut self, _: usize, _: &[f32], _: &[f32], action: &mut [f32]) -> Result<()> {
        action.fill(0.0);
        Ok(())
    }
}

#[test]
fn an_episode_that_starts_solved_succeeds_after_one_step_and_is_counted_apart() {
    // an evaluation seed whose first episode starts 0.03 or closer to its goal:
    // the maze's noise (within 0.01 per axis) cannot take it out of 0.05
    let mut env = MazeEnv::new(MazeConfig::published()).unwrap();
    let solved_seed = (0..100_000u64)
        .find(|&s| {
            let seed = episode_seed(s, 0);
            env.reset(seed);
            let EpisodeStart::Maze { start, goal, .. } = env.start() else {
                return false;
            };
            let near = ((start[0] - goal[0]).powi(2) + (start[1] - goal[1]).powi(2)).sqrt() < 0.03;
            // planned at the first draw, so that the episode keeps this start
            near && !planner_seed(seed, 0).is_multiple_of(3)
        })
        .expect("a start near its goal in 100,000 draws");
    let protocol = TestProtocol {
        episodes: 6,
        steps: 20,
        seed: solved_seed,
    };
    let mut one = SingleEnv::new(&mut env);
    let eps = run(&mut one, &mut StandStill, &protocol).unwrap();
    let first = &eps[0];
    assert!(first.progress.started_solved, "{first:?}");
    assert!(first.success && first.steps == 1, "{first:?}");
    // standing still, the others move by the noise alone (within 0.01 per axis and step)
    for e in &eps[1..] {
        assert!(
            e.progress.box_displacement.abs() <= 0.01 * 20.0 * 1.5,
            "{e:?}"
        );
        assert_eq!(e.success, e.steps < protocol.steps, "{e:?}");
    }
    let report = EvalReport::of(protocol.seed, eps).unwrap();
    let unsolved: Vec<&TestEpisode> = report
        .test_episodes
        .iter()
        .filter(|e| !e.progress.started_solved)
        .collect();
    assert!(!unsolved.is_empty());
    let successes = report.test_episodes.iter().filter(|e| e.success).count();
    assert!(successes >= 1);
    assert_eq!(report.success_rate, successes as f64 / 6.0);
    assert_eq!(
        report.success_rate_unsolved,
        Some(unsolved.iter().filter(|e| e.success).count() as f64 / unsolved.len() as f64)
    );
    assert_eq!(
        report.started_solved,
        (6 - unsolved.len()) as f64 / 6.0,
        "{report:?}"
    );
    let steps: usize = report.test_episodes.iter().map(|e| e.steps).sum();
    assert_eq!(report.env_steps(), steps as u64);
}

#[test]
fn a_raised_stop_ends_the_evaluation() {
    let stop = Stop::new();
    stop.raise();
    let mut plans = FnPlanner::new(flaky_straight, None);
    let r = run_test_episodes(
        &mut open_maze(2),
        &mut RandomAgent::new(),
        &mut plans,
        &RewardFn::published(Scenario::Maze),
        &PROTOCOL,
        &stop,
    );
    assert!(matches!(r, Err(Error::Stopped)), "{r:?}");
    let none = TestProtocol {
        episodes: 0,
        ..PROTOCOL
    };
    assert!(run(&mut open_maze(1), &mut RandomAgent::new(), &none).is_err());
}
