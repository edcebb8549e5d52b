//! `run`: serves the planner, gRPC health and reflection on a bound listener until shutdown.

use crate::config::PlannerConfig;
use crate::error::Result;
use crate::service::PlannerService;
use l2e_proto::v1::planner_server::PlannerServer;
use std::future::Future;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tonic::server::NamedService;
use tracing::{info, warn};

/// Largest request the server decodes (a full batch of maze problems with many obstacles).
pub const MAX_REQUEST_BYTES: usize = 64 << 20;

/// The fully-qualified name of the planner service (`l2e.v1.Planner`).
pub const SERVICE_NAME: &str = <PlannerServer<PlannerService> as NamedService>::NAME;

/// Serves `l2e.v1.Planner`, `grpc.health.v1.Health` (SERVING for
/// `l2e.v1.Planner` and `""`) and reflection (v1, v1alpha) on `listener`, with TLS and
/// the token check of `config.security` (health stays open), until
/// `shutdown` completes; then health turns NOT_SERVING, in-flight calls
/// finish (connections still open after `config.drain_timeout` are closed)
/// and the function returns.
///
/// Responses can be larger than tonic's default 4 MiB decoding limit
/// (4096 obstacle plans are about 10 MB): clients set
/// `max_decoding_message_size` accordingly.
pub async fn run(
    config: PlannerConfig,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<()> {
    let addr = listener.local_addr()?;
    let service = PlannerService::new(config.clone())?;
    let drain_timeout = config.drain_timeout;
    let (reporter, health, reflection, reflection_v1alpha) =
        l2e_runtime::serve::health_and_reflection(SERVICE_NAME).await?;
    let (began, shutdown_began) = oneshot::channel::<()>();
    let shutdown = async move {
        shutdown.await;
        info!("shutting down");
        let _ = began.send(());
        l2e_runtime::serve::set_not_serving(&reporter, SERVICE_NAME).await;
    };
    info!(
        %addr,
        workers = config.workers,
        digest = %config.run.digest(),
        tls = config.security.tls.is_some(),
        token = config.security.token.is_some(),
        "planner serving"
    );
    let incoming = l2e_runtime::serve::incoming(listener);
    let serve = config
        .security
        .server_builder()?
        .add_service(health)
        .add_service(reflection)
        .add_service(reflection_v1alpha)
        .add_service(PlannerServer::new(service).max_decoding_message_size(MAX_REQUEST_BYTES))
        .serve_with_incoming_shutdown(incoming, shutdown);
    let drain_deadline = async move {
        match shutdown_began.await {
            Ok(()) => tokio::time::sleep(drain_timeout).await,
            // The server ended on its own; its result decides.
            Err(_) => std::future::pending().await,
        }
    };
    tokio::select! {
        served = serve => served?,
        () = drain_deadline => warn!(
            drain_timeout_s = drain_timeout.as_secs_f64(),
            "connections still open after the drain timeout; closing them"
        ),
    }
    info!("planner stopped");
    Ok(())
}
