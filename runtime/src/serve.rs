//! Serving plumbing shared by every l2e gRPC server and client: health, reflection, TCP_NODELAY incoming connections closed when idle, HTTP/2 keep-alive, endpoint URLs.

pub use crate::idle::{IdleIncoming, IdleIo};
use std::time::Duration;
use tokio::net::TcpListener;
use tonic::transport::Server;
use tonic::transport::server::TcpIncoming;
use tonic_health::ServingStatus;
use tonic_health::pb::health_server::{Health, HealthServer};
use tonic_health::server::HealthReporter;
use tonic_reflection::server::v1::{ServerReflection, ServerReflectionServer};
use tonic_reflection::server::v1alpha;

/// The standard companions of an l2e service: gRPC health (SERVING for
/// `service` and for `""`) and reflection, v1 and v1alpha (the one stock
/// clients such as Python's `grpcio-reflection` and older `grpcurl` ask), over
/// the l2e.v1 and health descriptor sets. Turn health off at shutdown with
/// [`set_not_serving`].
pub async fn health_and_reflection(
    service: &'static str,
) -> Result<
    (
        HealthReporter,
        HealthServer<impl Health>,
        ServerReflectionServer<impl ServerReflection>,
        v1alpha::ServerReflectionServer<impl v1alpha::ServerReflection>,
    ),
    tonic_reflection::server::Error,
> {
    let (reporter, health) = tonic_health::server::health_reporter();
    for name in [service, ""] {
        reporter
            .set_service_status(name, ServingStatus::Serving)
            .await;
    }
    let builder = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(l2e_proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
            .with_service_name(service)
            .with_service_name("grpc.health.v1.Health")
            .with_service_name("grpc.reflection.v1.ServerReflection")
            .with_service_name("grpc.reflection.v1alpha.ServerReflection")
    };
    Ok((
        reporter,
        health,
        builder().build_v1()?,
        builder().build_v1alpha()?,
    ))
}

/// Marks `service` and `""` NOT_SERVING (the first step of a drain).
pub async fn set_not_serving(reporter: &HealthReporter, service: &'static str) {
    for name in [service, ""] {
        reporter
            .set_service_status(name, ServingStatus::NotServing)
            .await;
    }
}

/// How long a connection may send nothing before it is closed; servers ping
/// every third of it ([`keepalive`]), so a live peer always answers in time.
pub const CONNECTION_IDLE: Duration = Duration::from_secs(60);

/// The listener's connections with TCP_NODELAY (without it a response's
/// frames wait on delayed ACKs, about 40 ms a call on loopback), each closed
/// after [`CONNECTION_IDLE`] without a byte from the peer.
pub fn incoming(listener: TcpListener) -> IdleIncoming {
    incoming_idle(listener, CONNECTION_IDLE)
}

/// The same with another idle limit (a server with its own, in tests).
pub fn incoming_idle(listener: TcpListener, idle: Duration) -> IdleIncoming {
    IdleIncoming::new(TcpIncoming::from(listener).with_nodelay(Some(true)), idle)
}

/// HTTP/2 keep-alive for connections closed after `idle` without a byte: a
/// ping every third of it, answered within another third.
pub fn keepalive<L>(builder: Server<L>, idle: Duration) -> Server<L> {
    builder
        .http2_keepalive_interval(Some(idle / 3))
        .http2_keepalive_timeout(Some(idle / 3))
}

/// Largest gRPC message any l2e service or client sends or receives (weights
/// of the paper's networks are a few MB, batches of 256 well under one; a
/// shard's episode limit is below it, so an oversized episode gets a
/// REJECTED ack naming that limit instead of a transport error). The one
/// definition: every server and client imports it.
pub const MAX_MESSAGE_BYTES: usize = 64 << 20;

/// `http://` in front of an endpoint given as `host:port`; a URL is kept as it is.
pub fn endpoint_url(endpoint: &str) -> String {
    if endpoint.contains("://") {
        endpoint.to_owned()
    } else {
        format!("http://{endpoint}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn endpoints_become_urls() {
        assert_eq!(super::endpoint_url("127.0.0.1:5"), "http://127.0.0.1:5");
        assert_eq!(super::endpoint_url("https://h:5"), "https://h:5");
    }
}
