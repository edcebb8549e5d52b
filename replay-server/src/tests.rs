//! Property and unit tests of the shard: sampled rows agree with stored episodes and plans, no dangling plan, idempotent inserts, exact restore, torn tails, validation.

use crate::config::ShardConfig;
use crate::shard::{Outcome, Shard};
use crate::store::{Batch, InputMode, Source};
use l2e_core::config::{ConfigSource, OwnPlanJoins, RunConfig, TimeLimitDone};
use l2e_core::relabel::{GoalPair, Relabeler, goal_reached};
use l2e_core::reward::is_success;
use l2e_proto::conv::le_bytes_to_f32s;
use l2e_proto::v1 as pb;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

const L: usize = 4;

/// A maze run config with plans of L = 4 states and the given replay keys.
pub(crate) fn maze_config(strategy: &str, keys: &[(&str, String)]) -> RunConfig {
    let mut s = ConfigSource::new();
    s.set("run.scenario", "maze").unwrap();
    s.set("plan.length", &L.to_string()).unwrap();
    let mut parts = strategy.split(':');
    let name = parts.next().unwrap();
    s.set("replay.strategy", name).unwrap();
    let params: Vec<&str> = parts.collect();
    match name {
        "uniform" => s.set("replay.n", params[0]).unwrap(),
        "bias" => {
            s.set("replay.n", params[0]).unwrap();
            s.set("replay.m", params[1]).unwrap();
        }
        "her-future" | "her-episode" => s.set("replay.k", params[0]).unwrap(),
        _ => {}
    }
    s.set("env.episode_len", "8").unwrap();
    s.set("replay.batch_size", "1").unwrap();
    s.set("replay.min_size", "1").unwrap();
    s.set("replay.rate_limiter", "false").unwrap();
    for (k, v) in keys {
        s.set(k, v).unwrap();
    }
    s.build().unwrap()
}

/// A random maze episode of `steps` transitions whose achieved goals wander near its plan.
pub(crate) fn maze_episode(
    rng: &mut ChaCha8Rng,
    actor: &str,
    seq: u64,
    steps: usize,
) -> pb::Episode {
    let d = 2;
    let states: Vec<f32> = (0..L * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut achieved = Vec::with_capacity(steps * d);
    for t in 0..steps {
        let k = (t * L / steps.max(1)).min(L - 1);
        for j in 0..d {
            let noise = if rng.random_bool(0.5) { 0.02 } else { 0.3 };
            achieved.push(states[k * d + j] + rng.random_range(-noise..noise));
        }
    }
    pb::Episode {
        actor_id: actor.into(),
        sequence: seq,
        scenario: pb::Scenario::Maze as i32,
        plan: Some(pb::Plan {
            length: L as u32,
            dim: d as u32,
            states,
            ..Default::default()
        }),
        steps: steps as u32,
        obs_dim: 2,
        observations: (0..(steps + 1) * 2)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        action_dim: 2,
        actions: (0..steps * 2)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        goal_dim: 2,
        achieved_goals: achieved,
        terminated: rng.random_bool(0.3),
        success: rng.random_bool(0.5),
        ..Default::default()
    }
}

/// Checks every sampled row against the inserted episodes and plans.
fn check_rows(shard: &Shard, inserted: &Inserted, plans: &[Vec<f32>], batch: &Batch) {
    let lay = *shard.layout();
    let col = |b: &[u8]| le_bytes_to_f32s(b).unwrap();
    let (obs, next, act, rew, done) = (
        col(&batch.obs),
        col(&batch.next_obs),
        col(&batch.action),
        col(&batch.reward),
        col(&batch.done),
    );
    let w = lay.row_width();
    assert_eq!(obs.len(), batch.rows * w);
    let mut relabeler = Relabeler::new(*shard.reward_fn());
    for (i, row) in batch.provenance.iter().enumerate() {
        let (actor, seq, own) = shard.with_store(|s| {
            let e = s.episode(row.eid).expect("sampled episode is stored");
            (e.actor_id.to_string(), e.sequence, e.plan_id)
        });
        let ep = &inserted[&(actor, seq)];
        let t = row.t;
        let od = lay.obs_dim;
        assert_eq!(
            &obs[i * w..i * w + od],
            &ep.observations[t * od..(t + 1) * od],
            "obs of row {i}"
        );
        assert_eq!(
            &next[i * w..i * w + od],
            &ep.observations[(t + 1) * od..(t + 2) * od],
            "next obs is the next step's"
        );
        assert_eq!(&act[i * 2..i * 2 + 2], &ep.actions[t * 2..t * 2 + 2]);
        // the last transition: terminal in every copy of a terminated episode,
        // in the real copy of one that ran out of time (the published default)
        let last = t + 1 == ep.steps as usize;
        let real = row.source == Source::Real;
        let time_limit = lay.time_limit_done == TimeLimitDone::Real;
        let want_done = last && (ep.terminated || (real && time_limit));
        assert_eq!(done[i], f32::from(u8::from(want_done)), "done of row {i}");
        let ach = &ep.achieved_goals;
        let (cond, reward): (Vec<f32>, f32) = match (lay.mode, row.source) {
            (InputMode::Plan, Source::Real) | (InputMode::Plan, Source::Plan(_)) => {
                let id = if let Source::Plan(id) = row.source {
                    id
                } else {
                    own
                };
                let plan = &plans[id as usize];
                let mut out = vec![0.0; ep.steps as usize];
                relabeler.plan_rewards(ach, plan, &mut out).unwrap();
                (plan.clone(), out[t])
            }
            (InputMode::Goal, Source::Real) => {
                let last = plans[own as usize][(L - 1) * 2..].to_vec();
                let hit = is_success(lay.scenario, &ach[t * 2..t * 2 + 2], &last);
                (last, if hit { 1.0 } else { 0.0 })
            }
            (InputMode::Goal, Source::Goal(g)) => {
                let pair = GoalPair {
                    transition: t as u16,
                    goal: g as u16,
                };
                let hit = goal_reached(lay.scenario, ach, pair);
                (ach[g * 2..g * 2 + 2].to_vec(), if hit { 1.0 } else { 0.0 })
            }
            other => panic!("unexpected row {other:?}"),
        };
        // maze encoding = none: the encoding is the flattened plan
        assert_eq!(
            &obs[i * w + od..(i + 1) * w],
            &cond[..],
            "encoding of row {i}"
        );
        assert_eq!(&next[i * w + od..(i + 1) * w], &cond[..]);
        assert_eq!(
            rew[i].to_bits(),
            reward.to_bits(),
            "reward of row {i} ({:?})",
            row.source
        );
    }
}

#[derive(Debug, Clone)]
enum Op {
    Insert { actor: u8, steps: usize },
    Repeat(usize),
    Bad(usize),
    Snapshot,
}

fn ops() -> impl Strategy<Value = Vec<Op>> {
    let op = prop_oneof![
        6 => (0u8..3, 1usize..9).prop_map(|(actor, steps)| Op::Insert { actor, steps }),
        1 => (0usize..100).prop_map(Op::Repeat),
        1 => (0usize..100).prop_map(Op::Bad),
        1 => Just(Op::Snapshot),
    ];
    proptest::collection::vec(op, 1..30)
}

/// Inserted episodes by idempotency key.
type Inserted = HashMap<(String, u64), pb::Episode>;
/// A way to break an episode, with the field the rejection must name.
type Breaker = (Box<dyn Fn(&mut pb::Episode)>, &'static str);

const STRATEGIES: [&str; 6] = [
    "none",
    "uniform:3",
    "bias:2:5",
    "her-future:2",
    "her-episode:1",
    "her-final",
];

/// Runs `ops` on `shard`, checking the invariants after each; returns the inserted episodes and plans by id.
fn drive(shard: &Shard, ops: &[Op], seed: u64) -> (Inserted, Vec<Vec<f32>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut inserted = HashMap::new();
    let mut order: Vec<pb::Episode> = Vec::new();
    let mut plans = Vec::new();
    let mut seqs = [0u64; 3];
    for op in ops {
        let before = shard.with_store(|s| (s.episodes_len(), s.real(), s.relabelled()));
        match op {
            Op::Insert { actor, steps } => {
                let a = format!("actor-{actor}");
                let ep = maze_episode(&mut rng, &a, seqs[*actor as usize], *steps);
                seqs[*actor as usize] += 1;
                let r = shard.insert_blocking(ep.clone()).unwrap();
                assert!(matches!(r.outcome, Outcome::Stored(_)), "{:?}", r.outcome);
                plans.push(ep.plan.as_ref().unwrap().states.clone());
                inserted.insert((a, ep.sequence), ep.clone());
                order.push(ep);
            }
            Op::Repeat(i) if !order.is_empty() => {
                let ep = order[i % order.len()].clone();
                let r = shard.insert_blocking(ep).unwrap();
                assert!(matches!(r.outcome, Outcome::Duplicate), "{:?}", r.outcome);
                assert_eq!(
                    shard.with_store(|s| (s.episodes_len(), s.real(), s.relabelled())),
                    before
                );
            }
            Op::Bad(i) => {
                let mut ep = maze_episode(&mut rng, "bad", *i as u64, 3);
                match i % 4 {
                    0 => ep.observations[1] = f32::NAN,
                    1 => ep.actions.pop().map(|_| ()).unwrap_or(()),
                    2 => ep.scenario = pb::Scenario::PushBasic as i32,
                    _ => ep.plan.as_mut().unwrap().length = 7,
                }
                let r = shard.insert_blocking(ep).unwrap();
                assert!(
                    matches!(
                        r.outcome,
                        Outcome::Rejected(crate::Error::InvalidArgument { .. })
                    ),
                    "{:?}",
                    r.outcome
                );
                assert_eq!(
                    shard.with_store(|s| (s.episodes_len(), s.real(), s.relabelled())),
                    before
                );
            }
            Op::Repeat(_) => {}
            Op::Snapshot => {
                shard.snapshot().unwrap();
            }
        }
        shard.with_store(|s| s.check_invariants()).unwrap();
    }
    (inserted, plans)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn sampled_rows_match_stored_episodes_and_plans(
        strategy in 0usize..STRATEGIES.len(),
        capacity in 40usize..160,
        real_only in any::<bool>(),
        pool in 1usize..6,
        ops in ops(),
        seed in any::<u64>(),
    ) {
        let counts = if real_only { "real" } else { "all" };
        let run = maze_config(STRATEGIES[strategy], &[
            ("replay.capacity", capacity.to_string()),
            ("replay.capacity_counts", counts.to_string()),
            ("replay.pool_capacity", pool.to_string()),
        ]);
        let shard = Shard::open(ShardConfig::new(run, 0)).unwrap();
        let (inserted, plans) = drive(&shard, &ops, seed);
        if shard.stored_real() > 0 {
            let mut batch = Batch::default();
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 1);
            shard.sample_blocking(&mut rng, 64, &mut batch, true).unwrap();
            check_rows(&shard, &inserted, &plans, &batch);
        }
    }

    #[test]
    fn restore_is_exact_and_keys_survive(
        strategy in 0usize..STRATEGIES.len(),
        pool in 1usize..6,
        ops in ops(),
        seed in any::<u64>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let run = maze_config(STRATEGIES[strategy], &[
            ("replay.capacity", "60".to_string()),
            ("replay.pool_capacity", pool.to_string()),
            ("replay.fsync", "never".to_string()),
        ]);
        let cfg = ShardConfig::new(run, 0).with_data_dir(dir.path());
        let shard = Shard::open(cfg.clone()).unwrap();
        let (inserted, plans) = drive(&shard, &ops, seed);
        let snapshot = |s: &Shard| s.with_store(|st| (st.episodes().cloned().collect::<Vec<_>>(), st.plans().clone(), st.real(), st.relabelled(), st.evicted(), st.next_eid()));
        let before = snapshot(&shard);
        let pool_before = (shard.pool_ids(), shard.stats.actor_counts());
        drop(shard);
        let again = Shard::open(cfg).unwrap();
        prop_assert_eq!(snapshot(&again), before);
        prop_assert_eq!((again.pool_ids(), again.stats.actor_counts()), pool_before);
        again.with_store(|s| s.check_invariants()).unwrap();
        for ep in inserted.values() {
            let r = again.insert_blocking(ep.clone()).unwrap();
            prop_assert!(matches!(r.outcome, Outcome::Duplicate));
        }
        if again.stored_real() > 0 {
            let mut batch = Batch::default();
            again.sample_blocking(&mut ChaCha8Rng::seed_from_u64(5), 32, &mut batch, true).unwrap();
            check_rows(&again, &inserted, &plans, &batch);
        }
    }
}

#[test]
fn uniform_sampling_covers_real_and_relabelled_in_proportion() {
    let run = maze_config("uniform:3", &[("replay.capacity", "100000".into())]);
    let shard = Shard::open(ShardConfig::new(run, 0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for seq in 0..20 {
        shard
            .insert_blocking(maze_episode(&mut rng, "a", seq, 10))
            .unwrap();
    }
    // the own plan joins the pool first: the first episode too has 3 copies
    let (real, relabelled) = shard.with_store(|s| (s.real(), s.relabelled()));
    assert_eq!((real, relabelled), (200, 20 * 3 * 10));
    let mut batch = Batch::default();
    let mut n_rel = 0;
    for _ in 0..50 {
        shard
            .sample_blocking(&mut rng, 256, &mut batch, false)
            .unwrap();
        n_rel += batch.relabelled;
    }
    let frac = n_rel as f64 / (50.0 * 256.0);
    let want = relabelled as f64 / (real + relabelled) as f64;
    assert!((frac - want).abs() < 0.02, "{frac} vs {want}");
}

/// The plan ids of the copies of every stored episode, oldest first.
fn copy_plans(shard: &Shard) -> Vec<Vec<u64>> {
    shard.with_store(|s| {
        s.episodes()
            .map(|e| match &e.copies {
                crate::store::Copies::Plans(ids) => ids.to_vec(),
                _ => vec![],
            })
            .collect()
    })
}

#[test]
fn the_own_plan_is_a_candidate_only_when_it_joins_the_pool_before_relabelling() {
    let shard = |order: &str| {
        let keys = [("replay.own_plan_joins_pool", order.to_owned())];
        Shard::open(ShardConfig::new(maze_config("uniform:300", &keys), 0)).unwrap()
    };
    let (before, after) = (shard("before"), shard("after"));
    assert_eq!(
        before.config().run.replay().own_plan_joins_pool,
        OwnPlanJoins::Before
    );
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let eps: Vec<pb::Episode> = (0..2).map(|q| maze_episode(&mut rng, "a", q, 6)).collect();
    for ep in &eps {
        before.insert_blocking(ep.clone()).unwrap();
        after.insert_blocking(ep.clone()).unwrap();
    }
    // before: the first episode is replayed with its own plan (id 0), the
    // second with plan 0 and its own (id 1), drawn uniformly from the two
    let b = copy_plans(&before);
    assert_eq!(b[0], vec![0; 300]);
    let own = b[1].iter().filter(|&&id| id == 1).count();
    assert!(
        (100..200).contains(&own),
        "{own} of 300 copies with the own plan"
    );
    assert!(b[1].iter().all(|&id| id <= 1));
    // after: no candidate for the first, only plan 0 for the second
    let a = copy_plans(&after);
    assert_eq!((a[0].len(), a[1].clone()), (0, vec![0; 300]));
    // the rows of own-plan copies carry the episode's own plan and rewards
    let plans: Vec<Vec<f32>> = eps
        .iter()
        .map(|e| e.plan.as_ref().unwrap().states.clone())
        .collect();
    let inserted: Inserted = eps
        .iter()
        .map(|e| ((e.actor_id.clone(), e.sequence), e.clone()))
        .collect();
    let mut batch = Batch::default();
    before
        .sample_blocking(&mut rng, 256, &mut batch, true)
        .unwrap();
    assert!(batch.provenance.iter().any(|r| r.source == Source::Plan(1)));
    check_rows(&before, &inserted, &plans, &batch);
}

#[test]
fn the_time_limit_transition_is_terminal_in_the_real_copy_only_when_published() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let eps: Vec<pb::Episode> = (0..3)
        .map(|q| pb::Episode {
            terminated: false,
            ..maze_episode(&mut rng, "a", q, 8)
        })
        .collect();
    for (value, want) in [("real", TimeLimitDone::Real), ("none", TimeLimitDone::None)] {
        let keys = [("replay.time_limit_done", value.to_owned())];
        let shard = Shard::open(ShardConfig::new(maze_config("uniform:2", &keys), 0)).unwrap();
        assert_eq!(shard.layout().time_limit_done, want);
        for ep in &eps {
            shard.insert_blocking(ep.clone()).unwrap();
        }
        let mut batch = Batch::default();
        shard
            .sample_blocking(&mut rng, 2000, &mut batch, true)
            .unwrap();
        let done = le_bytes_to_f32s(&batch.done).unwrap();
        let (mut real_last, mut copy_last) = (0, 0);
        for (row, &d) in batch.provenance.iter().zip(&done) {
            let last = row.t == 7;
            match (row.source, last) {
                (Source::Real, true) => {
                    real_last += 1;
                    assert_eq!(d, f32::from(u8::from(want == TimeLimitDone::Real)));
                }
                (_, true) => {
                    copy_last += 1;
                    assert_eq!(d, 0.0, "a relabelled copy bootstraps at the time limit");
                }
                (_, false) => assert_eq!(d, 0.0, "only the last transition can be terminal"),
            }
        }
        assert!(real_last > 0 && copy_last > 0, "{real_last} {copy_last}");
    }
}

#[test]
fn torn_tail_is_cut_and_never_served() {
    let dir = tempfile::tempdir().unwrap();
    let run = maze_config("bias:2:4", &[("replay.fsync", "always".into())]);
    let cfg = ShardConfig::new(run, 0).with_data_dir(dir.path());
    let shard = Shard::open(cfg.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let eps: Vec<_> = (0..6).map(|s| maze_episode(&mut rng, "a", s, 5)).collect();
    for ep in &eps {
        shard.insert_blocking(ep.clone()).unwrap();
    }
    drop(shard);
    let path = crate::snapshot::wal_path(dir.path(), 0, 0);
    let len = std::fs::metadata(&path).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(len - 3)
        .unwrap();
    let again = Shard::open(cfg.clone()).unwrap();
    assert!(again.recovery().cut_bytes > 0);
    assert_eq!(again.with_store(|s| s.episodes_len()), 5);
    again.with_store(|s| s.check_invariants()).unwrap();
    // the torn episode was never acknowledged: sending it again stores it
    let r = again.insert_blocking(eps[5].clone()).unwrap();
    assert!(matches!(r.outcome, Outcome::Stored(_)));
    drop(again);
    let third = Shard::open(cfg).unwrap();
    assert_eq!(third.recovery().cut_bytes, 0);
    assert_eq!(third.with_store(|s| s.episodes_len()), 6);
}

#[test]
fn bad_episodes_name_the_field() {
    let run = maze_config("none", &[]);
    let shard = Shard::open(ShardConfig::new(run, 0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let cases: Vec<Breaker> = vec![
        (
            Box::new(|e| e.observations[3] = f32::NAN),
            "Episode.observations[3]",
        ),
        (
            Box::new(|e| e.achieved_goals[0] = f32::INFINITY),
            "Episode.achieved_goals[0]",
        ),
        (
            Box::new(|e| e.plan.as_mut().unwrap().states[1] = f32::NAN),
            "Episode.plan.states[1]",
        ),
        (
            Box::new(|e| {
                e.actions.pop();
            }),
            "Episode.actions",
        ),
        (Box::new(|e| e.scenario = 99), "Episode.scenario"),
        (
            Box::new(|e| e.scenario = pb::Scenario::PushObstacle as i32),
            "Episode.scenario",
        ),
        (Box::new(|e| e.obs_dim = 3), "Episode.observations"),
        (Box::new(|e| e.plan = None), "Episode.plan"),
        (
            Box::new(|e| e.plan.as_mut().unwrap().encoding = vec![0.0; 3]),
            "Episode.plan.encoding",
        ),
        (Box::new(|e| e.actor_id.clear()), "Episode.actor_id"),
    ];
    for (i, (mutate, field)) in cases.iter().enumerate() {
        let mut ep = maze_episode(&mut rng, "a", i as u64, 4);
        mutate(&mut ep);
        let r = shard.insert_blocking(ep).unwrap();
        match r.outcome {
            Outcome::Rejected(crate::Error::InvalidArgument { field: f, .. }) => {
                assert_eq!(f, *field, "case {i}")
            }
            other => panic!("case {i}: {other:?}"),
        }
    }
    assert_eq!(shard.with_store(|s| s.episodes_len()), 0);
    let mut big = maze_episode(&mut rng, "a", 100, 4);
    big.steps = 70_000;
    let r = shard.insert_blocking(big).unwrap();
    assert!(matches!(r.outcome, Outcome::Rejected(_)));
}

#[test]
fn plans_outlive_the_pool_while_referenced() {
    // pool of 1 plan: every stored copy's plan has left the pool
    let run = maze_config(
        "uniform:2",
        &[
            ("replay.pool_capacity", "1".into()),
            ("replay.capacity", "100000".into()),
        ],
    );
    let shard = Shard::open(ShardConfig::new(run, 0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for seq in 0..10 {
        shard
            .insert_blocking(maze_episode(&mut rng, "a", seq, 3))
            .unwrap();
    }
    assert_eq!(shard.pool_len(), 1);
    shard.with_store(|s| {
        s.check_invariants().unwrap();
        assert_eq!(
            s.plans().len(),
            10,
            "each episode's own plan; copies reuse them"
        );
    });
}

#[test]
fn the_weight_ring_grows_and_eviction_wraps_it() {
    for capacity in ["100000", "300"] {
        let run = maze_config(
            "bias:2:3",
            &[
                ("replay.capacity", capacity.into()),
                ("replay.pool_capacity", "7".into()),
            ],
        );
        let shard = Shard::open(ShardConfig::new(run, 0)).unwrap();
        let ops: Vec<Op> = (0..300)
            .map(|i| Op::Insert {
                actor: (i % 3) as u8,
                steps: 1 + i % 5,
            })
            .collect();
        let (inserted, plans) = drive(&shard, &ops, 11);
        let mut batch = Batch::default();
        shard
            .sample_blocking(&mut ChaCha8Rng::seed_from_u64(2), 512, &mut batch, true)
            .unwrap();
        check_rows(&shard, &inserted, &plans, &batch);
    }
}

#[test]
fn snapshot_cuts_the_log_and_restores_with_later_records() {
    let dir = tempfile::tempdir().unwrap();
    let run = maze_config(
        "uniform:2",
        &[
            ("replay.pool_capacity", "3".into()),
            ("replay.capacity", "80".into()),
        ],
    );
    let cfg = ShardConfig::new(run, 0).with_data_dir(dir.path());
    let shard = Shard::open(cfg.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let eps: Vec<_> = (0..30).map(|s| maze_episode(&mut rng, "a", s, 4)).collect();
    for ep in &eps[..20] {
        shard.insert_blocking(ep.clone()).unwrap();
    }
    shard.snapshot().unwrap().unwrap();
    assert_eq!(
        crate::snapshot::generations(dir.path(), 0).unwrap(),
        vec![1],
        "older generations deleted"
    );
    for ep in &eps[20..] {
        shard.insert_blocking(ep.clone()).unwrap();
    }
    let before = shard.with_store(|s| {
        (
            s.episodes().cloned().collect::<Vec<_>>(),
            s.plans().clone(),
            s.evicted(),
        )
    });
    let ids = shard.pool_ids();
    drop(shard);
    let again = Shard::open(cfg).unwrap();
    assert_eq!(
        again.recovery().records,
        10,
        "only the records after the snapshot are replayed"
    );
    assert_eq!(
        again.with_store(|s| (
            s.episodes().cloned().collect::<Vec<_>>(),
            s.plans().clone(),
            s.evicted()
        )),
        before
    );
    assert_eq!(again.pool_ids(), ids);
    for ep in &eps {
        assert!(matches!(
            again.insert_blocking(ep.clone()).unwrap().outcome,
            Outcome::Duplicate
        ));
    }
}

#[test]
fn episodes_over_the_byte_limit_are_rejected() {
    let run = maze_config("none", &[]);
    let mut cfg = ShardConfig::new(run, 0);
    cfg.limits.max_episode_bytes = 200;
    let shard = Shard::open(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    match shard
        .insert_blocking(maze_episode(&mut rng, "a", 0, 8))
        .unwrap()
        .outcome
    {
        Outcome::Rejected(crate::Error::Exhausted {
            field,
            limit,
            value,
            ..
        }) => {
            assert_eq!(field, "Episode");
            assert_eq!((limit, value), ("--max-episode-bytes", 200));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        shard
            .insert_blocking(maze_episode(&mut rng, "a", 1, 1))
            .unwrap()
            .outcome,
        Outcome::Stored(_)
    ));
}

#[test]
fn concurrent_inserts_of_the_same_keys_store_each_once() {
    let dir = tempfile::tempdir().unwrap();
    let run = maze_config("bias:2:4", &[("replay.fsync", "never".into())]);
    let cfg = ShardConfig::new(run, 0).with_data_dir(dir.path());
    let shard = Shard::open(cfg.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let eps: Vec<_> = (0..25).map(|s| maze_episode(&mut rng, "a", s, 6)).collect();
    let stored = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| {
                for ep in &eps {
                    if let Outcome::Stored(_) = shard.insert_blocking(ep.clone()).unwrap().outcome {
                        stored.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    assert_eq!(stored.into_inner(), 25);
    shard.with_store(|s| {
        s.check_invariants().unwrap();
        assert_eq!(s.episodes_len(), 25);
    });
    let before = shard.with_store(|s| s.episodes().cloned().collect::<Vec<_>>());
    drop(shard);
    let again = Shard::open(cfg).unwrap();
    assert_eq!(
        again.with_store(|s| s.episodes().cloned().collect::<Vec<_>>()),
        before
    );
}

/// A pushing episode whose box moves 0.15 along +x per step; plan of L states from (0, 0) to (0.9, 0).
fn push_episode(actor: &str, seq: u64, steps: usize) -> pb::Episode {
    let state = |x: f32| [0.1, 0.2, 0.14, x, 0.0, 0.65];
    let states: Vec<f32> = (0..L)
        .flat_map(|k| state(0.9 * k as f32 / (L - 1) as f32))
        .collect();
    let achieved: Vec<f32> = (0..steps)
        .flat_map(|t| state(0.15 * (t + 1) as f32))
        .collect();
    let mut obs = Vec::new();
    for t in 0..=steps {
        obs.extend(state(0.15 * t as f32));
        obs.extend([1.0, 0.0, 0.0, 0.0]);
    }
    pb::Episode {
        actor_id: actor.into(),
        sequence: seq,
        scenario: pb::Scenario::PushBasic as i32,
        plan: Some(pb::Plan {
            length: L as u32,
            dim: 6,
            states,
            encoding: vec![0.0, 0.0, 0.9, 0.0],
            ..Default::default()
        }),
        steps: steps as u32,
        obs_dim: 10,
        observations: obs,
        action_dim: 3,
        actions: vec![0.5; steps * 3],
        goal_dim: 6,
        achieved_goals: achieved,
        ..Default::default()
    }
}

#[test]
fn push_her_rows_carry_the_box_goal_and_its_binary_reward() {
    let mut s = ConfigSource::new();
    s.set("run.scenario", "push-basic").unwrap();
    s.set("plan.length", &L.to_string()).unwrap();
    s.set("replay.strategy", "her-final").unwrap();
    s.set("env.episode_len", "6").unwrap();
    s.set("replay.batch_size", "1").unwrap();
    s.set("replay.min_size", "1").unwrap();
    s.set("replay.rate_limiter", "false").unwrap();
    let run = s.build().unwrap();
    assert_eq!(run.policy_input_dim(), 13);
    let shard = Shard::open(ShardConfig::new(run, 0)).unwrap();
    // observation 10 + box goal 3 (not the 6-D state)
    assert_eq!(shard.layout().row_width(), 13);
    let r = shard.insert_blocking(push_episode("p", 0, 6)).unwrap();
    assert!(matches!(r.outcome, Outcome::Stored(_)), "{:?}", r.outcome);
    let mut batch = Batch::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    shard
        .sample_blocking(&mut rng, 256, &mut batch, true)
        .unwrap();
    let obs = le_bytes_to_f32s(&batch.obs).unwrap();
    let rew = le_bytes_to_f32s(&batch.reward).unwrap();
    let (mut hits, mut misses) = (0, 0);
    for (row, r) in obs.chunks(13).zip(&rew) {
        let (box_x, goal) = (row[3], &row[10..13]);
        assert_eq!(
            goal[1..],
            [0.0, 0.65],
            "the goal is the box position: {row:?}"
        );
        // real rows: the plan's goal 0.9; HER final rows: the box's last position 0.9
        assert!((goal[0] - 0.9).abs() < 1e-6, "{row:?}");
        // reached after the row's step: the box then is at box_x + 0.15
        let reached = (box_x + 0.15 - goal[0]).abs() < 0.1;
        assert_eq!(*r, f32::from(u8::from(reached)), "{row:?}");
        if reached {
            hits += 1;
        } else {
            misses += 1;
        }
    }
    assert!(hits > 0 && misses > 0);
}

#[test]
fn real_goal_her_rows_are_rewarded_for_the_real_goal_whatever_goal_they_carry() {
    let mut s = ConfigSource::new();
    s.set("run.scenario", "push-basic").unwrap();
    s.set("plan.length", &L.to_string()).unwrap();
    // episode goals include the row's own achieved goal, whose hindsight reward is 1
    s.set("replay.strategy", "her-episode").unwrap();
    s.set("replay.k", "4").unwrap();
    s.set("replay.her_reward", "real-goal").unwrap();
    s.set("env.episode_len", "6").unwrap();
    s.set("replay.batch_size", "1").unwrap();
    s.set("replay.min_size", "1").unwrap();
    s.set("replay.rate_limiter", "false").unwrap();
    let shard = Shard::open(ShardConfig::new(s.build().unwrap(), 0)).unwrap();
    let r = shard.insert_blocking(push_episode("p", 0, 6)).unwrap();
    assert!(matches!(r.outcome, Outcome::Stored(_)), "{:?}", r.outcome);
    let mut batch = Batch::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    shard
        .sample_blocking(&mut rng, 256, &mut batch, true)
        .unwrap();
    let obs = le_bytes_to_f32s(&batch.obs).unwrap();
    let rew = le_bytes_to_f32s(&batch.reward).unwrap();
    let mut relabelled_would_differ = 0;
    for (row, r) in obs.chunks(13).zip(&rew) {
        let (box_x, goal_x) = (row[3], row[10]);
        // the real goal is the plan's last box position, x = 0.9
        let real = (box_x + 0.15 - 0.9).abs() < 0.1;
        assert_eq!(*r, f32::from(u8::from(real)), "{row:?}");
        let relabelled = (box_x + 0.15 - goal_x).abs() < 0.1;
        relabelled_would_differ += usize::from(relabelled != real);
    }
    assert!(
        relabelled_would_differ > 0,
        "some rows carry a goal whose hindsight reward differs"
    );
    let mut s = ConfigSource::new();
    s.set("replay.strategy", "bias").unwrap();
    s.set("replay.her_reward", "real-goal").unwrap();
    let e = s.build().unwrap_err().to_string();
    assert!(e.contains("replay.her_reward"), "{e}");
}

#[test]
fn status_reports_where_each_actor_sequence_continues() {
    let shard = Shard::open(ShardConfig::new(maze_config("none", &[]), 0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (actor, seq) in [("a", 0), ("a", 1), ("b", 4), ("a", 3)] {
        shard
            .insert_blocking(maze_episode(&mut rng, actor, seq, 4))
            .unwrap();
    }
    // received but not yet stored (waiting for the rate limiter or a worker)
    shard.arrive(&maze_episode(&mut rng, "c", 9, 4)).unwrap();
    shard.arrive(&maze_episode(&mut rng, "a", 1, 4)).unwrap();
    let st = shard.status(0.0, "");
    let Some(pb::status::Detail::Replay(r)) = st.detail else {
        panic!("{st:?}")
    };
    assert_eq!(r.actor_next_sequence.get("a"), Some(&4));
    assert_eq!(r.actor_next_sequence.get("b"), Some(&5));
    assert_eq!(r.actor_next_sequence.get("c"), Some(&10));
    assert_eq!(r.actor_next_sequence.len(), 3);
}
