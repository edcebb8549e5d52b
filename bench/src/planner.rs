//! Micro-benchmarks of the planners and the gRPC service for `l2e bench` and the criterion bench, with the random problems they plan.
//!
//! Problems are drawn as the environments draw them (reference 4.1 to 4.3),
//! from a ChaCha8 stream seeded with `seed`, before the clock starts.

use crate::{Error, Result};
use l2e_core::Scenario;
use l2e_core::config::RunConfig;
use l2e_planner::PlannerConfig;
use l2e_planner::run;
use l2e_planning::manhattan::{self, PushProblem};
use l2e_planning::rrt::{self, MazeProblem};
use l2e_planning::sample::{random_maze_problem, random_push_problem};
use l2e_proto::v1 as pb;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Basic-pushing Manhattan plans (L = 50) per second on the calling thread.
pub fn manhattan_plans_per_s(plans: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let problems: Vec<PushProblem> = (0..plans.max(1))
        .map(|_| random_push_problem(&mut rng))
        .collect();
    let t0 = Instant::now();
    for p in &problems {
        let m = manhattan::plan(p, 50, 0, false, &mut rng).expect("valid basic problem");
        std::hint::black_box(&m);
    }
    problems.len() as f64 / t0.elapsed().as_secs_f64().max(1e-12)
}

/// What [`rrt_bench`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RrtBench {
    /// Problems attempted.
    pub attempts: usize,
    /// Problems that gave a plan.
    pub plans: usize,
    /// Wall time per attempted problem, in milliseconds.
    pub ms_per_attempt: f64,
    /// Wall time per plan obtained (failed attempts' time included), in milliseconds.
    pub ms_per_plan: f64,
}

/// RRT* (published parameters, L = 20) on `attempts` random maze problems on the calling thread.
pub fn rrt_bench(attempts: usize, seed: u64) -> RrtBench {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let attempts = attempts.max(1);
    let problems: Vec<MazeProblem> = (0..attempts)
        .map(|_| random_maze_problem(&mut rng))
        .collect();
    let mut plans = 0;
    let t0 = Instant::now();
    for (i, p) in problems.iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(i as u64));
        match rrt::plan(p, 20, &mut rng) {
            Ok(m) => {
                plans += 1;
                std::hint::black_box(&m);
            }
            Err(l2e_planning::Error::NoPath { .. }) => {}
            Err(e) => panic!("random maze problem {i} is invalid: {e}"),
        }
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    RrtBench {
        attempts,
        plans,
        ms_per_attempt: ms / attempts as f64,
        ms_per_plan: ms / plans.max(1) as f64,
    }
}

/// Milliseconds of RRT* per plan obtained over `plans` attempted random maze
/// problems (the time of attempts without a path, which the actor would
/// redraw, is included; [`rrt_bench`] also reports time per attempt).
pub fn rrt_ms_per_plan(plans: usize, seed: u64) -> f64 {
    rrt_bench(plans, seed).ms_per_plan
}

/// A PlanBatch request of `size` basic-pushing problems (default L) with seeds from `seed`.
pub fn push_batch_request<R: Rng + ?Sized>(
    size: usize,
    seed: u64,
    rng: &mut R,
) -> pb::PlanBatchRequest {
    let problems = (0..size)
        .map(|i| {
            let p = random_push_problem(rng);
            pb::PlanProblem {
                scenario: pb::Scenario::PushBasic as i32,
                problem: Some(pb::plan_problem::Problem::Push(pb::PushProblem {
                    finger_x: p.finger[0],
                    finger_y: p.finger[1],
                    finger_z: p.finger[2],
                    box_x: p.box_xy[0],
                    box_y: p.box_xy[1],
                    box_z: p.box_z,
                    goal_x: p.goal[0],
                    goal_y: p.goal[1],
                })),
                length: 0,
                intermediate_keyframes: 0,
                seed: seed.wrapping_add(i as u64),
            }
        })
        .collect();
    pb::PlanBatchRequest { problems }
}

/// Plans per second through gRPC: starts the server in-process on
/// 127.0.0.1:0 with `workers` planner threads, then one client sends
/// `batches` PlanBatch requests of `batch_size` basic-pushing problems one
/// after the other (after one warm-up batch) and checks every result.
pub fn grpc_plans_per_s(
    batches: usize,
    batch_size: usize,
    workers: usize,
    seed: u64,
) -> Result<f64> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let mut config = PlannerConfig::new(RunConfig::default_for(Scenario::PushBasic));
        config.workers = workers;
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(run(config, listener, async {
            let _ = stopped.await;
        }));
        let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))?
            .connect()
            .await?;
        let mut client =
            pb::planner_client::PlannerClient::new(channel).max_decoding_message_size(usize::MAX);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let requests: Vec<_> = (0..=batches)
            .map(|b| {
                push_batch_request(
                    batch_size,
                    seed.wrapping_add((b * batch_size) as u64),
                    &mut rng,
                )
            })
            .collect();
        let rpc = |e: tonic::Status| Error::Internal {
            reason: format!("PlanBatch failed: {e}"),
        };
        let mut planned = 0;
        let mut t0 = Instant::now();
        for (b, request) in requests.into_iter().enumerate() {
            if b == 1 {
                // Batch 0 warms the connection and the workers up.
                t0 = Instant::now();
                planned = 0;
            }
            let results = client
                .plan_batch(request)
                .await
                .map_err(rpc)?
                .into_inner()
                .results;
            let ok = results
                .iter()
                .filter(|r| matches!(r.result, Some(pb::plan_result::Result::Plan(_))))
                .count();
            if ok != batch_size {
                return Err(Error::Internal {
                    reason: format!("{ok} of {batch_size} problems planned"),
                });
            }
            planned += ok;
        }
        let rate = planned as f64 / t0.elapsed().as_secs_f64().max(1e-12);
        let _ = stop.send(());
        server.await.map_err(|e| Error::Internal {
            reason: format!("server task: {e}"),
        })??;
        Ok(rate)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn benches_run() {
        assert!(manhattan_plans_per_s(100, 0) > 0.0);
        let r = rrt_bench(20, 0);
        assert_eq!(r.attempts, 20);
        assert!(r.plans >= 10, "{r:?}");
        assert!(r.ms_per_plan >= r.ms_per_attempt);
        assert!(grpc_plans_per_s(2, 16, 2, 0).unwrap() > 0.0);
    }
}
