//! Client-side balancing over every address a service name resolves to (a
//! Kubernetes headless Service in front of several planner pods): the name is
//! re-resolved periodically, replicas that appear or go away are added and
//! removed, and calls spread over the replicas (tower's power-of-two-choices
//! balancer inside tonic), so that a long-lived connection no longer pins a
//! client to one pod.

use std::collections::BTreeSet;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::mpsc::Sender;
use tonic::transport::channel::Change;
use tonic::transport::{Channel, Endpoint};
use tracing::{debug, warn};

use crate::client::ClientSecurity;
use crate::{Error, Result};

/// How often a balanced channel resolves its name again.
pub const REFRESH: Duration = Duration::from_secs(10);

/// The addresses a `host:port` authority resolves to.
pub type Resolved = std::io::Result<Vec<SocketAddr>>;

/// Resolves a `host:port` authority to its addresses (DNS by default, see
/// [`dns`]; tests give a fixed list).
pub type Resolver =
    Arc<dyn Fn(String) -> Pin<Box<dyn Future<Output = Resolved> + Send>> + Send + Sync>;

/// The system resolver (`getaddrinfo` through tokio): every A and AAAA record.
pub fn dns() -> Resolver {
    Arc::new(|authority| {
        Box::pin(async move { Ok(tokio::net::lookup_host(authority).await?.collect()) })
    })
}

/// What a balanced channel connects to: the endpoint as given, its host and
/// its `host:port`.
#[derive(Debug, Clone)]
struct Target {
    endpoint: String,
    host: String,
    authority: String,
}

impl Target {
    fn parse(endpoint: &str) -> Result<Self> {
        let bad = |reason: &str| Error::Resolve {
            endpoint: endpoint.to_owned(),
            reason: reason.to_owned(),
        };
        let uri: http::Uri = crate::serve::endpoint_url(endpoint)
            .parse()
            .map_err(|e: http::uri::InvalidUri| bad(&e.to_string()))?;
        let host = uri
            .host()
            .filter(|h| !h.is_empty())
            .ok_or_else(|| bad("no host"))?;
        let port = uri.port_u16().ok_or_else(|| bad("no port"))?;
        let host = host
            .trim_start_matches('[')
            .trim_end_matches(']')
            .to_owned();
        let authority = if host.contains(':') {
            format!("[{host}]:{port}")
        } else {
            format!("{host}:{port}")
        };
        Ok(Target {
            endpoint: endpoint.to_owned(),
            host,
            authority,
        })
    }

    /// The current addresses, sorted and without repeats; an error when the
    /// name does not resolve or resolves to nothing.
    async fn resolve(&self, resolver: &Resolver) -> Result<BTreeSet<SocketAddr>> {
        let addrs: BTreeSet<SocketAddr> = resolver(self.authority.clone())
            .await
            .map_err(|e| Error::Resolve {
                endpoint: self.endpoint.clone(),
                reason: e.to_string(),
            })?
            .into_iter()
            .collect();
        if addrs.is_empty() {
            return Err(Error::Resolve {
                endpoint: self.endpoint.clone(),
                reason: "resolves to no address".to_owned(),
            });
        }
        Ok(addrs)
    }
}

/// A channel that balances calls over every address `endpoint`
/// (`host:port` or a URL) resolves to, re-resolving every `refresh`. Each
/// address gets the endpoint `security` makes for it (TLS checked against the
/// name, not the address) after `configure` (timeouts, keepalive).
/// Connections are made lazily: a call waits for a replica that answers. The
/// name must resolve to at least one address now; later failures keep the
/// addresses last seen. The refresh task ends when the channel is dropped.
pub async fn balanced_channel(
    endpoint: &str,
    security: &ClientSecurity,
    resolver: Resolver,
    refresh: Duration,
    configure: impl Fn(Endpoint) -> Endpoint + Send + Sync + 'static,
) -> Result<Channel> {
    let target = Target::parse(endpoint)?;
    let first = target.resolve(&resolver).await?;
    let make = {
        let security = security.clone();
        let target = target.clone();
        move |addr: SocketAddr| -> Result<Endpoint> {
            security
                .endpoint_at(&target.endpoint, &target.host, addr)
                .map(&configure)
                .map_err(|e| Error::Resolve {
                    endpoint: target.endpoint.clone(),
                    reason: e.to_string(),
                })
        }
    };
    let (channel, changes) = Channel::balance_channel::<SocketAddr>(64);
    let mut current = BTreeSet::new();
    update(&changes, &make, &mut current, first).await?;
    tokio::spawn(async move {
        loop {
            tokio::time::sleep(refresh).await;
            if changes.is_closed() {
                return;
            }
            match target.resolve(&resolver).await {
                Ok(next) => {
                    if let Err(e) = update(&changes, &make, &mut current, next).await {
                        debug!(endpoint = %target.endpoint, error = %e, "balanced channel closed");
                        return;
                    }
                }
                Err(e) => {
                    warn!(endpoint = %target.endpoint, error = %e, kept = current.len(), "re-resolving failed; keeping the addresses last seen")
                }
            }
        }
    });
    Ok(channel)
}

/// Sends the balancer the addresses that came and went since `current`.
async fn update(
    changes: &Sender<Change<SocketAddr, Endpoint>>,
    make: &impl Fn(SocketAddr) -> Result<Endpoint>,
    current: &mut BTreeSet<SocketAddr>,
    next: BTreeSet<SocketAddr>,
) -> Result<()> {
    let closed = |_| Error::Resolve {
        endpoint: "balanced channel".to_owned(),
        reason: "closed".to_owned(),
    };
    for gone in current.difference(&next) {
        debug!(addr = %gone, "replica removed");
        changes.send(Change::Remove(*gone)).await.map_err(closed)?;
    }
    for new in next.difference(current) {
        debug!(addr = %new, "replica added");
        changes
            .send(Change::Insert(*new, make(*new)?))
            .await
            .map_err(closed)?;
    }
    *current = next;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_name_host_and_authority() {
        let t = Target::parse("planner:50051").unwrap();
        assert_eq!(
            (t.host.as_str(), t.authority.as_str()),
            ("planner", "planner:50051")
        );
        let t = Target::parse("https://[::1]:7").unwrap();
        assert_eq!((t.host.as_str(), t.authority.as_str()), ("::1", "[::1]:7"));
        for bad in ["planner", "http://:5", "a b:1"] {
            assert!(Target::parse(bad).is_err(), "{bad}");
        }
    }

    #[tokio::test]
    async fn the_system_resolver_resolves_localhost_and_nothing_is_an_error() {
        let t = Target::parse("localhost:9").unwrap();
        let addrs = t.resolve(&dns()).await.unwrap();
        assert!(
            addrs.iter().all(|a| a.ip().is_loopback() && a.port() == 9),
            "{addrs:?}"
        );
        let empty: Resolver = Arc::new(|_| Box::pin(async { Ok(Vec::new()) }));
        let e = t.resolve(&empty).await.unwrap_err().to_string();
        assert!(e.contains("no address"), "{e}");
    }
}
