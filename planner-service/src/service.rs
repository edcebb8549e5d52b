//! The `l2e.v1.Planner` gRPC service: validation on the runtime, planning on a rayon pool, results in request order.

use crate::config::{FAIR_CHUNK_PER_WORKER, PlannerConfig};
use crate::error::{Error, Result};
use crate::stats::Stats;
use l2e_planning::problem::Task;
use l2e_proto::v1 as pb;
use l2e_proto::v1::planner_server::Planner;
use rayon::prelude::*;
use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::oneshot;
use tonic::{Request, Response, Status};
use tracing::{debug, instrument, warn};

/// The planner service: a worker pool of `workers` threads and the counters Status reports.
pub struct PlannerService {
    config: Arc<PlannerConfig>,
    digest: String,
    pool: rayon::ThreadPool,
    stats: Arc<Stats>,
    started: Instant,
}

impl std::fmt::Debug for PlannerService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerService")
            .field("workers", &self.config.workers)
            .field("digest", &self.digest)
            .finish_non_exhaustive()
    }
}

impl PlannerService {
    /// Validates the configuration and starts the worker pool.
    pub fn new(config: PlannerConfig) -> Result<Self> {
        config.validate()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(config.workers)
            .thread_name(|i| format!("planner-{i}"))
            .build()
            .map_err(|e| Error::WorkerPool {
                reason: e.to_string(),
            })?;
        Ok(PlannerService {
            digest: config.run.digest(),
            config: Arc::new(config),
            pool,
            stats: Arc::new(Stats::default()),
            started: Instant::now(),
        })
    }

    /// Plans the tasks on the worker pool (in parallel) and returns one
    /// result per task, in order; the async caller only waits. The tasks go
    /// to the pool a chunk at a time ([`FAIR_CHUNK_PER_WORKER`] per worker),
    /// so concurrent calls take turns: a single plan waits for at most one
    /// chunk of another call's batch.
    pub async fn plan_tasks(&self, mut tasks: Vec<Task>) -> Result<Vec<Result<pb::Plan>>> {
        self.check_response(&tasks)?;
        let chunk = (self.config.workers * FAIR_CHUNK_PER_WORKER).max(1);
        let mut results = Vec::with_capacity(tasks.len());
        while !tasks.is_empty() {
            let rest = tasks.split_off(chunk.min(tasks.len()));
            results.extend(self.plan_chunk(std::mem::replace(&mut tasks, rest)).await?);
        }
        Ok(results)
    }

    /// Refuses a call whose plans could exceed `max_response_bytes`.
    fn check_response(&self, tasks: &[Task]) -> Result<()> {
        let bytes: usize = tasks.iter().map(Task::response_bytes).sum();
        if bytes > self.config.max_response_bytes {
            Stats::bump(&self.stats.invalid_requests);
            return Err(Error::Exhausted {
                field: "problems".into(),
                reason: format!("{} plans would take up to {bytes} bytes", tasks.len()),
                limit: "--max-response-bytes",
                value: self.config.max_response_bytes as u64,
            });
        }
        Ok(())
    }

    /// Plans one chunk of tasks on the pool.
    async fn plan_chunk(&self, tasks: Vec<Task>) -> Result<Vec<Result<pb::Plan>>> {
        let (tx, rx) = oneshot::channel();
        let (config, stats) = (self.config.clone(), self.stats.clone());
        self.pool.spawn(move || {
            let results = std::panic::catch_unwind(AssertUnwindSafe(|| {
                tasks
                    .par_iter()
                    .map(|t| {
                        let t0 = Instant::now();
                        let r = t.solve(&config.defaults()).map_err(Error::from);
                        stats.record_problem(t0.elapsed(), r.is_ok());
                        r
                    })
                    .collect::<Vec<_>>()
            }));
            // The receiver is gone only when the call was cancelled.
            let _ = tx.send(results);
        });
        match rx.await {
            Ok(Ok(results)) => Ok(results),
            Ok(Err(_)) => Err(Error::Internal {
                reason: "a planner worker panicked".into(),
            }),
            Err(_) => Err(Error::WorkerPool {
                reason: "the worker pool dropped a job".into(),
            }),
        }
    }

    fn reject(&self, e: Error) -> Status {
        Stats::bump(&self.stats.invalid_requests);
        debug!(error = %e, "request rejected");
        e.into()
    }

    /// The Status message (role planner, counters, latency quantiles and histogram).
    pub fn status(&self) -> pb::Status {
        let s = &self.stats;
        let planner = pb::PlannerStatus {
            plans_served: Stats::get(&s.plans_served),
            requests: Stats::get(&s.requests),
            failures: Stats::get(&s.failures),
            plan_p50_ms: s.latency.quantile_ms(0.5),
            plan_p99_ms: s.latency.quantile_ms(0.99),
        };
        let counters: HashMap<String, f64> = [
            ("requests", Stats::get(&s.requests)),
            ("invalid_requests", Stats::get(&s.invalid_requests)),
            ("problems", Stats::get(&s.problems)),
            ("plans_served", Stats::get(&s.plans_served)),
            ("failures", Stats::get(&s.failures)),
            ("workers", self.config.workers as u64),
            ("max_batch", self.config.max_batch as u64),
            ("max_response_bytes", self.config.max_response_bytes as u64),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v as f64))
        .collect();
        let labels = HashMap::from([(
            "scenario".to_owned(),
            self.config.run.scenario().name().to_owned(),
        )]);
        pb::Status {
            role: pb::Role::Planner as i32,
            version: env!("CARGO_PKG_VERSION").to_owned(),
            uptime_seconds: self.started.elapsed().as_secs_f64(),
            config_digest: self.digest.clone(),
            counters,
            labels,
            instance: "planner".to_owned(),
            latency_histograms: HashMap::from([(
                l2e_runtime::latency::PLAN.to_owned(),
                s.latency.snapshot(),
            )]),
            detail: Some(pb::status::Detail::Planner(planner)),
        }
    }
}

#[tonic::async_trait]
impl Planner for PlannerService {
    #[instrument(skip_all, fields(seed))]
    async fn plan(
        &self,
        request: Request<pb::PlanRequest>,
    ) -> Result<Response<pb::PlanResponse>, Status> {
        Stats::bump(&self.stats.requests);
        let problem = request.into_inner().problem;
        let task = match problem {
            None => Err(Error::invalid("problem", "missing")),
            Some(p) => {
                tracing::Span::current().record("seed", p.seed);
                Task::from_proto(&p, &self.config.defaults())
                    .map_err(|e| Error::from(e.within("problem")))
            }
        }
        .map_err(|e| self.reject(e))?;
        let result = self.plan_tasks(vec![task]).await?.pop();
        match result {
            Some(Ok(plan)) => Ok(Response::new(pb::PlanResponse { plan: Some(plan) })),
            Some(Err(e)) => {
                warn!(error = %e, "no plan");
                Err(e.into())
            }
            None => Err(Error::Internal {
                reason: "no result for the problem".into(),
            }
            .into()),
        }
    }

    #[instrument(skip_all, fields(problems = request.get_ref().problems.len(), failures))]
    async fn plan_batch(
        &self,
        request: Request<pb::PlanBatchRequest>,
    ) -> Result<Response<pb::PlanBatchResponse>, Status> {
        Stats::bump(&self.stats.requests);
        let problems = request.into_inner().problems;
        if problems.len() > self.config.max_batch {
            return Err(self.reject(Error::Exhausted {
                field: "problems".into(),
                reason: format!("a batch of {} problems is too large", problems.len()),
                limit: "--max-batch",
                value: self.config.max_batch as u64,
            }));
        }
        // The first bad problem rejects the whole call.
        let tasks = problems
            .iter()
            .enumerate()
            .map(|(i, p)| {
                Task::from_proto(p, &self.config.defaults())
                    .map_err(|e| Error::from(e.within(&format!("problems[{i}]"))))
            })
            .collect::<Result<Vec<_>>>()
            .map_err(|e| self.reject(e))?;
        let results = self.plan_tasks(tasks).await?;
        let mut failures = 0;
        let results = results
            .into_iter()
            .map(|r| pb::PlanResult {
                result: Some(match r {
                    Ok(plan) => pb::plan_result::Result::Plan(plan),
                    Err(e) => {
                        failures += 1;
                        pb::plan_result::Result::Error(e.to_string())
                    }
                }),
            })
            .collect();
        tracing::Span::current().record("failures", failures);
        Ok(Response::new(pb::PlanBatchResponse { results }))
    }

    #[instrument(skip_all)]
    async fn status(
        &self,
        _request: Request<pb::StatusRequest>,
    ) -> Result<Response<pb::Status>, Status> {
        Ok(Response::new(PlannerService::status(self)))
    }
}
