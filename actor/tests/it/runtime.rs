//! The actor runtime across processes: the real `l2e-actor` binary, replay shards in child processes with their logs, a planner in process, real iceoryx2 weights.

use crate::cluster;

use anyhow::Result;
use cluster::*;
use l2e_actor::policy::synthetic_export;
use l2e_core::curve::read_rows;
use std::collections::{BTreeMap, HashMap};
use std::time::Duration;

/// The replay child process (run by `spawn_replay`; a no-op otherwise).
#[test]
#[ignore = "run by the runtime tests in a child process"]
fn replay_child() {
    replay_child_main();
}

/// Sequences of `actor` in `episodes`, with their counts.
fn sequences(episodes: &[l2e_proto::v1::Episode], actor: &str) -> BTreeMap<u64, usize> {
    let mut m = BTreeMap::new();
    for e in episodes.iter().filter(|e| e.actor_id == actor) {
        *m.entry(e.sequence).or_insert(0) += 1;
    }
    m
}

/// Every sequence 0..n exactly once.
fn assert_exactly_once(seqs: &BTreeMap<u64, usize>, what: &str) -> u64 {
    let n = seqs.len() as u64;
    assert!(n > 0, "{what}: no episodes");
    for (i, (&s, &c)) in seqs.iter().enumerate() {
        assert_eq!(
            s, i as u64,
            "{what}: sequence numbers not contiguous at {i}"
        );
        assert_eq!(c, 1, "{what}: sequence {s} stored {c} times");
    }
    n
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_actors_two_shards_every_episode_in_exactly_one_shard() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (config, run) = write_config(dir.path(), &config_text(&unique_name("two"), 2, ""))?;
    let (planner, _planner_stop) = start_planner(&run).await?;
    let dirs = [dir.path().join("s0"), dir.path().join("s1")];
    let mut shards = Vec::new();
    for (i, d) in dirs.iter().enumerate() {
        std::fs::create_dir_all(d)?;
        shards.push(spawn_replay(&config, i as u32, d, "127.0.0.1:0")?);
    }
    let replay = format!("{},{}", shards[0].addr, shards[1].addr);
    // One actor per shard (ids chosen by the stable hash).
    let ids = [id_for_shard("a", 0, 2), id_for_shard("a", 1, 2)];
    let cfg = config.to_str().unwrap();
    let mut actors = Vec::new();
    for id in &ids {
        actors.push(spawn_actor(
            &[
                "--id",
                id,
                "--planner",
                &planner,
                "--replay",
                &replay,
                "--config",
                cfg,
                "--weights",
                "none",
                "--max-env-steps",
                "1000",
            ],
            id,
        )?);
    }
    for a in &mut actors {
        let status = a.wait(Duration::from_secs(40))?;
        assert!(status.success(), "{} exited with {status}", a.name);
    }
    // 1000 steps in waves of 4 envs x 50 steps: 5 waves, 20 episodes each.
    let want = 20u64;
    for (s, addr) in shards.iter().enumerate() {
        let r = replay_status(&addr.addr).await?;
        for (a, id) in ids.iter().enumerate() {
            let n = r.actor_episodes.get(id.as_str()).copied().unwrap_or(0);
            assert_eq!(n, if a == s { want } else { 0 }, "shard {s}, actor {id}");
        }
        assert_eq!(r.episodes_inserted, want);
        assert_eq!(r.duplicates, 0);
        assert_eq!(r.rejected, 0);
    }
    for (s, mut shard) in shards.into_iter().enumerate() {
        shard.kill();
        let eps = logged_episodes(&dirs[s], s as u32)?;
        let n = assert_exactly_once(&sequences(&eps, &ids[s]), &ids[s]);
        assert_eq!(n, want);
        assert!(
            eps.iter()
                .all(|e| e.actor_id == ids[s] && e.steps == 50 && e.weights_version == 0)
        );
    }
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_shard_episodes_spool_and_arrive_exactly_once() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (config, run) = write_config(dir.path(), &config_text(&unique_name("kill"), 1, ""))?;
    let (planner, _planner_stop) = start_planner(&run).await?;
    let data = dir.path().join("s0");
    std::fs::create_dir_all(&data)?;
    let mut shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
    let addr = shard.addr.clone();
    let id = "killer-0";
    let mut actor = spawn_actor(
        &[
            "--id",
            id,
            "--planner",
            &planner,
            "--replay",
            &addr,
            "--config",
            config.to_str().unwrap(),
            "--weights",
            "none",
            "--spool-episodes",
            "8",
        ],
        id,
    )?;
    let a = actor.addr.clone();
    wait_for(Duration::from_secs(20), "episodes stored", || async {
        let r = replay_status(&addr).await.ok()?;
        (r.episodes_inserted >= 12).then_some(())
    })
    .await?;
    shard.kill();
    // The spool fills and stepping pauses.
    wait_for(Duration::from_secs(20), "a full spool", || async {
        let (s, _) = actor_status(&a).await.ok()?;
        (s.spool_depth == 8).then_some(s)
    })
    .await?;
    // The wave in progress when the spool filled ends at its first push.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (paused, _) = actor_status(&a).await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (still, _) = actor_status(&a).await?;
    assert_eq!(
        still.env_steps, paused.env_steps,
        "stepping goes on with a full spool"
    );
    assert_eq!(still.spool_depth, 8);
    // Restart on the same port with the same log.
    shard = spawn_replay(&config, 0, &data, &addr)?;
    wait_for(Duration::from_secs(20), "the spool to drain", || async {
        let (s, _) = actor_status(&a).await.ok()?;
        (s.spool_depth < 4 && s.episodes > paused.episodes + 8).then_some(())
    })
    .await?;
    // Duplicates happen only on the resend right after the restart: both counts are settled now.
    let (_, counters) = actor_status(&a).await?;
    let r = replay_status(&shard.addr).await?;
    assert_eq!(
        r.duplicates as f64, counters["episodes_duplicate"],
        "every DUPLICATE the shard answered reached the actor"
    );
    assert_eq!(counters["episodes_rejected"], 0.0);
    assert!(counters["insert_streams"] >= 2.0, "the actor reconnected");
    assert!(actor.terminate(Duration::from_secs(20))?.success());
    let stored = replay_status(&shard.addr)
        .await?
        .actor_episodes
        .get(id)
        .copied()
        .unwrap_or(0);
    shard.kill();
    let eps = logged_episodes(&data, 0)?;
    let n = assert_exactly_once(&sequences(&eps, id), id);
    assert_eq!(n, stored, "the shard's count and its log agree");
    assert!(
        n > paused.episodes,
        "episodes spooled during the outage arrived"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_actor_restarted_under_its_id_continues_its_sequence() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (config, run) = write_config(dir.path(), &config_text(&unique_name("again"), 1, ""))?;
    let (planner, _planner_stop) = start_planner(&run).await?;
    let data = dir.path().join("s0");
    std::fs::create_dir_all(&data)?;
    let mut shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
    let id = "again-0";
    let cfg = config.to_str().unwrap().to_owned();
    let args = [
        "--id",
        id,
        "--planner",
        &planner,
        "--replay",
        &shard.addr,
        "--config",
        &cfg,
        "--weights",
        "none",
        "--max-env-steps",
        "400",
        "--spool-episodes",
        "8",
    ];
    // 400 steps in waves of 4 envs x 50 steps: 8 episodes per run; the second
    // run starts past what the first could still have had in its spool of 8
    for (run, next) in [(0u64, 8u64), (1, 24)] {
        let mut actor = spawn_actor(&args, id)?;
        let status = actor.wait(Duration::from_secs(40))?;
        assert!(status.success(), "run {run}: {status}");
        let r = replay_status(&shard.addr).await?;
        assert_eq!(r.actor_episodes.get(id).copied(), Some(8 * (run + 1)));
        assert_eq!(r.actor_next_sequence.get(id).copied(), Some(next));
        assert_eq!(r.duplicates, 0, "run {run}: episodes taken for duplicates");
    }
    shard.kill();
    let eps = logged_episodes(&data, 0)?;
    let seqs = sequences(&eps, id);
    let want: Vec<u64> = (0..8).chain(16..24).collect();
    assert_eq!(seqs.keys().copied().collect::<Vec<_>>(), want);
    assert!(seqs.values().all(|&c| c == 1), "{seqs:?}");
    // the second run drew new episode starts, not the first run's again
    let start = |seq: u64| {
        let e = eps.iter().find(|e| e.sequence == seq).unwrap();
        e.observations[..2].to_vec()
    };
    let first: Vec<_> = (0..8).map(start).collect();
    assert!(
        (16..24).all(|s| !first.contains(&start(s))),
        "episode starts repeat"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_subgoal_agent_takes_goal_conditioned_weights_only() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let name = unique_name("subgoal");
    let text = config_text(&name, 1, "[plan]\nsubgoals = true\n").replace(
        "strategy = \"uniform\"\nn = 10",
        "strategy = \"her-future\"\nk = 4",
    );
    let (config, run) = write_config(dir.path(), &text)?;
    assert!(run.goal_conditioned() && run.plan().subgoals);
    let (planner, _planner_stop) = start_planner(&run).await?;
    let data = dir.path().join("s0");
    std::fs::create_dir_all(&data)?;
    let mut shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
    let service = l2e_runtime::weights_bus::service_name(&name);
    let goal_width = run.scenario().obs_dim() + run.scenario().goal_dim();
    assert_eq!(run.policy_input_dim(), goal_width);
    // a plan-conditioned policy (the L2E input: observation + 20 x 2 plan) does not fit
    let plan_width = run.scenario().obs_dim() + 40;
    let weights = |input: usize, v: u64| synthetic_export(input, 2, &[32, 16], -3.0, v, v).unwrap();
    let size = weights(plan_width, 1)
        .len()
        .max(weights(goal_width, 1).len());
    let mut publisher = l2e_runtime::weights_bus::WeightsPublisher::open(&service, size)?;
    let id = "subgoal-0";
    let mut actor = spawn_actor(
        &[
            "--id",
            id,
            "--planner",
            &planner,
            "--replay",
            &shard.addr,
            "--config",
            config.to_str().unwrap(),
            "--weights",
            "shm",
        ],
        id,
    )?;
    let a = actor.addr.clone();
    publisher.publish(3, &weights(plan_width, 3))?;
    wait_for(Duration::from_secs(20), "the rejection", || async {
        let (_, c) = actor_status(&a).await.ok()?;
        (c.get("weights_rejected").copied().unwrap_or(0.0) >= 1.0).then_some(())
    })
    .await?;
    publisher.publish(4, &weights(goal_width, 4))?;
    wait_for(
        Duration::from_secs(20),
        "the goal-conditioned weights",
        || async {
            let (s, _) = actor_status(&a).await.ok()?;
            (s.weight_version == 4).then_some(())
        },
    )
    .await?;
    let (s, _) = actor_status(&a).await?;
    let after = s.episodes + 4;
    wait_for(
        Duration::from_secs(20),
        "episodes under version 4",
        || async {
            let (s, _) = actor_status(&a).await.ok()?;
            (s.episodes_acked >= after).then_some(())
        },
    )
    .await?;
    actor.terminate(Duration::from_secs(20))?;
    shard.kill();
    let eps = logged_episodes(&data, 0)?;
    assert!(eps.iter().any(|e| e.weights_version == 4));
    assert!(eps.iter().all(|e| e.weights_version != 3));
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn new_weights_on_shared_memory_reach_the_actor_and_its_episodes() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let name = unique_name("shm");
    // weights taken when a wave starts only: one version per wave below
    let wave_only = "\n[sac]\nweight_refresh_steps = 0\n";
    let (config, run) = write_config(dir.path(), &config_text(&name, 1, wave_only))?;
    let (planner, _planner_stop) = start_planner(&run).await?;
    let data = dir.path().join("s0");
    std::fs::create_dir_all(&data)?;
    let mut shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
    let service = l2e_runtime::weights_bus::service_name(&name);
    let input = run.policy_input_dim();
    let weights = |v: u64| synthetic_export(input, 2, &[32, 16], -3.0, v, v).unwrap();
    let mut publisher =
        l2e_runtime::weights_bus::WeightsPublisher::open(&service, weights(1).len())?;
    let id = "shm-0";
    let mut actor = spawn_actor(
        &[
            "--id",
            id,
            "--planner",
            &planner,
            "--replay",
            &shard.addr,
            "--config",
            config.to_str().unwrap(),
            "--weights",
            "shm",
        ],
        id,
    )?;
    let a = actor.addr.clone();
    for version in [7u64, 9] {
        publisher.publish(version, &weights(version))?;
        wait_for(Duration::from_secs(20), "the new version", || async {
            let (s, _) = actor_status(&a).await.ok()?;
            (s.weight_version == version).then_some(())
        })
        .await?;
        let (s, _) = actor_status(&a).await?;
        let after = s.episodes + 8;
        wait_for(
            Duration::from_secs(20),
            "episodes under the new version",
            || async {
                let (s, _) = actor_status(&a).await.ok()?;
                (s.episodes_acked >= after).then_some(())
            },
        )
        .await?;
    }
    actor.terminate(Duration::from_secs(20))?;
    shard.kill();
    let eps = logged_episodes(&data, 0)?;
    assert_exactly_once(&sequences(&eps, id), id);
    let mut by_seq: Vec<_> = eps
        .iter()
        .map(|e| (e.sequence, e.weights_version))
        .collect();
    by_seq.sort();
    let versions: Vec<u64> = by_seq.iter().map(|&(_, v)| v).collect();
    assert!(
        versions.windows(2).all(|w| w[0] <= w[1]),
        "versions go back: {versions:?}"
    );
    let counts: HashMap<u64, usize> = versions.iter().fold(HashMap::new(), |mut m, &v| {
        *m.entry(v).or_default() += 1;
        m
    });
    assert!(counts.get(&7).copied().unwrap_or(0) >= 4, "{counts:?}");
    assert!(counts.get(&9).copied().unwrap_or(0) >= 4, "{counts:?}");
    assert!(counts.keys().all(|v| [0, 7, 9].contains(v)), "{counts:?}");
    // One version per wave of 4 episodes: weights change only at episode starts.
    for wave in by_seq.chunks(4) {
        assert!(
            wave.iter().all(|&(_, v)| v == wave[0].1),
            "a wave mixes versions: {wave:?}"
        );
    }
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn evaluator_appends_curve_rows_and_sends_nothing() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (config, run) = write_config(dir.path(), &config_text(&unique_name("eval"), 1, ""))?;
    let (planner, _planner_stop) = start_planner(&run).await?;
    let data = dir.path().join("s0");
    std::fs::create_dir_all(&data)?;
    let shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
    let cfg = config.to_str().unwrap();
    let curve = dir.path().join("curve.csv");
    let mut evaluator = spawn_actor(
        &[
            "--id",
            "eval-0",
            "--planner",
            &planner,
            "--replay",
            &shard.addr,
            "--config",
            cfg,
            "--weights",
            "none",
            "--evaluate",
            "--curve",
            curve.to_str().unwrap(),
            "--max-env-steps",
            "1600",
        ],
        "evaluator",
    )?;
    let ev = evaluator.addr.clone();
    // Phase 1: 400 steps, then wait for the first evaluation; phase 2: 1200 more.
    for (id, steps, evaluations) in [("train-0", "400", 1u64), ("train-1", "1200", 2)] {
        let mut actor = spawn_actor(
            &[
                "--id",
                id,
                "--planner",
                &planner,
                "--replay",
                &shard.addr,
                "--config",
                cfg,
                "--weights",
                "none",
                "--max-env-steps",
                steps,
            ],
            id,
        )?;
        assert!(actor.wait(Duration::from_secs(40))?.success());
        if evaluations == 1 {
            wait_for(Duration::from_secs(20), "the first evaluation", || async {
                let (s, _) = actor_status(&ev).await.ok()?;
                (s.evaluations >= evaluations).then_some(())
            })
            .await?;
        }
    }
    assert!(evaluator.wait(Duration::from_secs(40))?.success());
    let rows = read_rows(&curve)?;
    assert!(rows.len() >= 2, "{rows:?}");
    assert!(
        rows.windows(2).all(|w| w[0].env_steps < w[1].env_steps),
        "{rows:?}"
    );
    assert!(rows[0].env_steps >= 400);
    for r in &rows {
        assert!((0.0..=1.0).contains(&r.success_rate) && r.mean_return.is_finite());
        assert_eq!(r.weight_version, 0);
    }
    let r = replay_status(&shard.addr).await?;
    assert!(
        !r.actor_episodes.contains_key("eval-0"),
        "the evaluator sent episodes"
    );
    assert_eq!(r.actor_episodes.get("train-0").copied(), Some(8));
    assert_eq!(r.actor_episodes.get("train-1").copied(), Some(24));
    assert_eq!(rows[0].env_steps, 400);
    assert_eq!(rows.last().unwrap().env_steps, 1600);
    Ok(())
}

/// How many calls the planner at `addr` has answered (its Status).
async fn planner_requests(addr: &str) -> Result<u64> {
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))?
        .connect()
        .await?;
    let status = l2e_proto::v1::planner_client::PlannerClient::new(channel)
        .status(l2e_proto::v1::StatusRequest::default())
        .await?
        .into_inner();
    match status.detail {
        Some(l2e_proto::v1::status::Detail::Planner(p)) => Ok(p.requests),
        other => anyhow::bail!("not a planner status: {other:?}"),
    }
}

/// Planner replicas behind one name (a headless Service) share an actor's
/// calls instead of one long-lived connection pinning it to one pod, and a
/// replica that goes away is dropped while the others keep answering.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planner_calls_spread_over_every_replica_the_name_resolves_to() -> Result<()> {
    use l2e_actor::env::EpisodeStart;
    use l2e_actor::runtime::planner::{PlannerClient, problem};
    use l2e_actor::runtime::stop::Stop;
    use std::net::SocketAddr;
    use std::sync::{Arc, Mutex};

    let dir = tempfile::tempdir()?;
    let (_, run) = write_config(dir.path(), &config_text(&unique_name("balance"), 1, ""))?;
    let (a, stop_a) = start_planner(&run).await?;
    let (b, _stop_b) = start_planner(&run).await?;
    let replicas: Arc<Mutex<Vec<SocketAddr>>> = Arc::new(Mutex::new(vec![a.parse()?, b.parse()?]));
    let resolver: l2e_runtime::client::balance::Resolver = {
        let replicas = replicas.clone();
        Arc::new(move |_name| {
            let addrs = replicas.lock().unwrap().clone();
            Box::pin(async move { Ok(addrs) })
        })
    };
    let mut client =
        PlannerClient::with_resolver("planner.test:50051", Duration::from_secs(5), resolver);
    let stop = Stop::default();
    let start = EpisodeStart::Maze {
        start: [0.1, 0.1],
        goal: [0.9, 0.9],
        obstacles: Vec::new(),
    };
    let ask = |i: u64| vec![problem(l2e_core::Scenario::Maze, &start, 20, 0, i)];
    for i in 0..40 {
        let plans = client.plan_batch(ask(i), &stop).await?;
        assert!(plans[0].is_ok(), "call {i}: {:?}", plans[0]);
    }
    let (na, nb) = (planner_requests(&a).await?, planner_requests(&b).await?);
    assert_eq!(na + nb, 40, "every call answered once: {na} + {nb}");
    assert!(na > 0 && nb > 0, "one replica got every call: {na} / {nb}");

    // Replica a goes away (and out of the name): every call still gets a plan, from b.
    replicas.lock().unwrap().retain(|r| r.to_string() != a);
    drop(stop_a);
    wait_for(Duration::from_secs(10), "replica a to stop", || async {
        planner_requests(&a).await.is_err().then_some(())
    })
    .await?;
    for i in 40..50 {
        let plans = client.plan_batch(ask(i), &stop).await?;
        assert!(
            plans[0].is_ok(),
            "call {i} after a replica left: {:?}",
            plans[0]
        );
    }
    let after = planner_requests(&b).await?;
    assert_eq!(
        after,
        nb + 10,
        "b answered {} of the 10 calls after a left",
        after - nb
    );
    Ok(())
}

/// An actor on shared-memory weights with `sac.weight_refresh_steps = every`
/// and episodes of `steps` steps, its shard and publisher.
struct RefreshRig {
    _dir: tempfile::TempDir,
    _planner_stop: tokio::sync::oneshot::Sender<()>,
    shard: Proc,
    actor: Proc,
    publisher: l2e_runtime::weights_bus::WeightsPublisher,
    weights: Box<dyn Fn(u64) -> Vec<u8>>,
}

impl RefreshRig {
    async fn start(every: u64, steps: usize) -> Result<Self> {
        let dir = tempfile::tempdir()?;
        let name = unique_name(&format!("refresh-{every}"));
        let extra = format!("\n[sac]\nweight_refresh_steps = {every}\n");
        // room for one such episode with its copies
        let text = config_text(&name, 1, &extra)
            .replace("episode_len = 50", &format!("episode_len = {steps}"))
            .replace(
                "n = 10\n",
                &format!("n = 10\ncapacity = {}\n", 11 * steps.max(100_000)),
            );
        let (config, run) = write_config(dir.path(), &text)?;
        let (planner, planner_stop) = start_planner(&run).await?;
        let data = dir.path().join("s0");
        std::fs::create_dir_all(&data)?;
        let shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
        let service = l2e_runtime::weights_bus::service_name(&name);
        let input = run.policy_input_dim();
        let weights = move |v: u64| synthetic_export(input, 2, &[32, 16], -3.0, v, v).unwrap();
        let publisher =
            l2e_runtime::weights_bus::WeightsPublisher::open(&service, weights(1).len())?;
        let id = format!("refresh-{every}");
        let actor = spawn_actor(
            &[
                "--id",
                &id,
                "--planner",
                &planner,
                "--replay",
                &shard.addr,
                "--config",
                config.to_str().unwrap(),
                "--weights",
                "shm",
            ],
            &id,
        )?;
        let a = actor.addr.clone();
        // the first wave is under way (warm-up actions) before any weights exist
        wait_for(Duration::from_secs(30), "the first steps", || async {
            let (s, _) = actor_status(&a).await.ok()?;
            (s.env_steps > 0).then_some(())
        })
        .await?;
        Ok(RefreshRig {
            _dir: dir,
            _planner_stop: planner_stop,
            shard,
            actor,
            publisher,
            weights: Box::new(weights),
        })
    }

    fn publish(&mut self, version: u64) -> Result<()> {
        let bytes = (self.weights)(version);
        self.publisher.publish(version, &bytes)?;
        Ok(())
    }

    /// The actor's Status once `f` holds for it.
    async fn until(
        &self,
        what: &str,
        f: impl Fn(&l2e_proto::v1::ActorStatus, &HashMap<String, f64>) -> bool,
    ) -> Result<(l2e_proto::v1::ActorStatus, HashMap<String, f64>)> {
        let a = self.actor.addr.clone();
        wait_for(Duration::from_secs(60), what, || async {
            let (s, c) = actor_status(&a).await.ok()?;
            f(&s, &c).then_some((s, c))
        })
        .await
    }

    fn stop(mut self) -> Result<()> {
        self.actor.terminate(Duration::from_secs(20))?;
        self.shard.kill();
        Ok(())
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn weights_published_mid_episode_are_taken_at_the_next_step() -> Result<()> {
    // episodes far longer than the test: no wave ends while it runs
    let mut rig = RefreshRig::start(1, 200_000).await?;
    for version in [7u64, 9] {
        rig.publish(version)?;
        let (s, c) = rig
            .until("the new version", |s, _| s.weight_version == version)
            .await?;
        assert_eq!(s.episodes, 0, "taken within the first episodes");
        assert_eq!(c["newest_weight_version"], version as f64);
        assert_eq!(s.policy_lag_updates, 0, "acting with the newest weights");
    }
    let (s, c) = rig
        .until("steps under version 9", |s, _| s.policy_age_steps >= 3)
        .await?;
    assert_eq!(s.weight_version, 9);
    assert_eq!(c["policy_lag_updates_mean"], 0.0);
    rig.stop()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn weights_wait_for_the_next_wave_with_refresh_steps_zero() -> Result<()> {
    let mut rig = RefreshRig::start(0, 3000).await?;
    rig.publish(7)?;
    let (s, _) = rig
        .until("version 7 received", |_, c| {
            c.get("newest_weight_version") == Some(&7.0)
        })
        .await?;
    assert!(
        s.weight_version == 0 || s.episodes >= 4,
        "taken before the wave ended: {s:?}"
    );
    let (s, _) = rig
        .until("version 7 taken", |s, _| s.weight_version == 7)
        .await?;
    assert!(s.episodes >= 4, "taken when a wave started: {s:?}");
    let after = s.episodes;
    // published just after a wave started: the actor sees it and waits
    rig.publish(9)?;
    let (s, _) = rig
        .until("version 9 received", |s, _| {
            s.policy_lag_updates == 2 || s.weight_version == 9
        })
        .await?;
    if s.weight_version == 7 {
        assert_eq!((s.policy_lag_updates, s.episodes), (2, after), "{s:?}");
    }
    let (s, c) = rig
        .until("version 9 taken", |s, _| s.weight_version == 9)
        .await?;
    assert!(
        s.episodes >= after + 4,
        "taken when the next wave started: {s:?}"
    );
    assert!(c["policy_lag_updates_mean"] > 0.0, "{c:?}");
    assert!(c["policy_age_steps_mean"] > 0.0, "{c:?}");
    rig.stop()
}
