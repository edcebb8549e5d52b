//! Shared-memory weights channel (iceoryx2 publish-subscribe, history 1): the learner publishes versioned safetensors bytes, actors on the same host take the newest.
//!
//! One service per run, named by [`service_name`]. The payload is a `[u8]` slice
//! holding the safetensors bytes; the version (learner step) travels in the `u64`
//! user header. Every process opens the service with the same settings (see
//! `open_service`): history 1, a subscriber buffer of 1 with safe overflow (a slow
//! actor only ever sees the newest weights), at most [`MAX_SUBSCRIBERS`] actors and
//! [`MAX_PUBLISHERS`] learners. Publisher and subscriber may start in either order:
//! a late subscriber gets the last published version at once, because the
//! publisher delivers its history whenever it updates its connections, which it
//! does after every publication and from a small background thread in between.
//!
//! # Deployment
//!
//! iceoryx2 keeps its data in POSIX shared memory (`/dev/shm`) and its service
//! and node bookkeeping under `/tmp/iceoryx2`; containers that talk over this
//! channel must share both (for example `ipc: host` or a shared `/dev/shm`
//! volume, plus a shared volume at `/tmp/iceoryx2`) and run as the same user.
//! Each publisher reserves a data segment of about
//! `(2 * MAX_SUBSCRIBERS + 2) * max_bytes` in `/dev/shm` (about 120 MiB for 3.5 MB
//! weights); only samples in use are touched, but size `/dev/shm` for the worst
//! case (Docker's default 64 MiB `shm_size` is too small: use 256 MiB or more),
//! or a busy publisher dies of `SIGBUS`.
//!
//! # Crashes
//!
//! A process killed without unwinding leaves its node, ports and data segment
//! behind. They are reclaimed automatically the next time any process creates an
//! iceoryx2 node (iceoryx2's dead-node clean-up), so a restarted learner or actor
//! cleans up after its predecessor. By hand: `iox2 node cleanup` (iceoryx2-cli),
//! or, with every l2e process stopped, `rm -rf /tmp/iceoryx2 /dev/shm/iox2_*`.

use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use tracing::{debug, info, warn};

use crate::error::{Error, Result};

/// The iceoryx2 service variant: thread-safe ports, so both ends are `Send`.
type Svc = ipc_threadsafe::Service;
type Factory = PortFactory<Svc, [u8], u64>;

/// Most actors (subscribers) one weights service accepts.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Most learners (publishers) one weights service accepts (2 so a restarted learner
/// can open the service before its predecessor's port has been reclaimed).
pub const MAX_PUBLISHERS: usize = 2;
/// Most processes (nodes) that may have the service open at once.
const MAX_NODES: usize = MAX_SUBSCRIBERS + MAX_PUBLISHERS + 4;
/// How often the publisher's background thread lets late subscribers connect.
const CONNECTION_INTERVAL: Duration = Duration::from_millis(10);
/// Longest run-name part of a service name (iceoryx2 allows 255 bytes in all).
const MAX_RUN_NAME_LEN: usize = 200;

/// Name of the weights service for a run: `"l2e/<run name>/weights"`.
///
/// iceoryx2 accepts ASCII service names of at most 255 bytes; characters other
/// than ASCII letters, digits, `-`, `_` and `.` become `_`, the run name is cut to
/// 200 bytes, and an empty run name becomes `_`.
pub fn service_name(run_name: &str) -> String {
    let mut run: String = run_name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .take(MAX_RUN_NAME_LEN)
        .collect();
    if run.is_empty() {
        run.push('_');
    }
    format!("l2e/{run}/weights")
}

/// The weights service of agent `agent` of a run's group, given the run's
/// service ([`service_name`]): agent 0 publishes on the run's service itself
/// (so a one-agent run is unchanged), agent `g > 0` on `<service>/agent-<g>`.
pub fn agent_service(service: &str, agent: usize) -> String {
    if agent == 0 {
        service.to_owned()
    } else {
        format!("{service}/agent-{agent}")
    }
}

/// One version of the policy weights, as received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Published {
    /// The version (learner step) the publisher attached.
    pub version: u64,
    /// The safetensors bytes.
    pub data: Vec<u8>,
}

fn bus_error(service: &str, op: &'static str, reason: impl ToString) -> Error {
    Error::WeightsBus {
        service: service.to_owned(),
        op,
        reason: reason.to_string(),
    }
}

/// Creates this process's node for `service` (signal handling left to l2e's own shutdown).
fn create_node(service: &str) -> Result<Node<Svc>> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| {
            bus_error(
                service,
                "create iceoryx2 node",
                format!("{e} (is /tmp/iceoryx2 writable and shared between the containers?)"),
            )
        })
}

/// Opens or creates the weights service. Every process must use exactly these
/// settings, or opening fails with an incompatibility error.
fn open_service(node: &Node<Svc>, service: &str) -> Result<Factory> {
    let name =
        ServiceName::new(service).map_err(|e| bus_error(service, "parse service name", e))?;
    node.service_builder(&name)
        .publish_subscribe::<[u8]>()
        .user_header::<u64>()
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(MAX_PUBLISHERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| {
            bus_error(
                service,
                "open service",
                format!(
                    "{e} (every process must open it with the same settings: same l2e build; \
                     see the weights_bus module doc for stale leftovers after a crash)"
                ),
            )
        })
}

/// Lets late subscribers connect (and receive the history) between publications.
struct ConnectionKeeper {
    stop: Option<Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl ConnectionKeeper {
    fn spawn(service: String, publisher: Arc<Publisher<Svc, [u8], u64>>) -> Result<Self> {
        let (stop, stopped) = mpsc::channel::<()>();
        let name = service.clone();
        let thread = std::thread::Builder::new()
            .name("l2e-weights-bus".into())
            .spawn(move || {
                let mut failing = false;
                // Runs until the publisher drops its end of the channel.
                while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(CONNECTION_INTERVAL)
                {
                    match publisher.update_connections() {
                        Ok(()) if failing => {
                            failing = false;
                            info!(service = %service, "weights publisher reconnected to every subscriber");
                        }
                        Ok(()) => {}
                        Err(e) if !failing => {
                            failing = true;
                            warn!(service = %service, error = %e, "weights publisher cannot connect to every subscriber");
                        }
                        Err(_) => {}
                    }
                }
            })
            .map_err(|e| bus_error(&name, "spawn connection thread", e))?;
        Ok(Self {
            stop: Some(stop),
            thread: Some(thread),
        })
    }
}

impl Drop for ConnectionKeeper {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Publishes weights versions to every subscriber of a service (the learner's end).
pub struct WeightsPublisher {
    // Field order is drop order: thread, port, service, node.
    _keeper: ConnectionKeeper,
    publisher: Arc<Publisher<Svc, [u8], u64>>,
    _factory: Factory,
    _node: Node<Svc>,
    service: String,
    max_bytes: usize,
}

impl std::fmt::Debug for WeightsPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WeightsPublisher")
            .field("service", &self.service)
            .field("max_bytes", &self.max_bytes)
            .finish_non_exhaustive()
    }
}

impl WeightsPublisher {
    /// Opens (or creates) the service; `max_bytes` is the largest payload expected.
    ///
    /// Larger payloads still go through: the publisher then allocates a new,
    /// larger shared-memory segment (power-of-two growth), and [`Self::publish`]
    /// fails with [`Error::WeightsBus`] only when that allocation fails.
    pub fn open(service: &str, max_bytes: usize) -> Result<Self> {
        let node = create_node(service)?;
        let factory = open_service(&node, service)?;
        let max_bytes = max_bytes.max(1);
        let publisher = factory
            .publisher_builder()
            .initial_max_slice_len(max_bytes)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| {
                bus_error(
                    service,
                    "create publisher",
                    format!(
                        "{e} (needs about {} MiB of /dev/shm; at most {MAX_PUBLISHERS} publishers)",
                        (2 * MAX_SUBSCRIBERS + 2) * max_bytes / (1 << 20) + 1
                    ),
                )
            })?;
        let publisher = Arc::new(publisher);
        let keeper = ConnectionKeeper::spawn(service.to_owned(), Arc::clone(&publisher))?;
        info!(service, max_bytes, "weights publisher open");
        Ok(Self {
            _keeper: keeper,
            publisher,
            _factory: factory,
            _node: node,
            service: service.to_owned(),
            max_bytes,
        })
    }

    /// Publishes one version (safetensors bytes); it is also kept as the history
    /// that subscribers opened later receive at once.
    pub fn publish(&mut self, version: u64, data: &[u8]) -> Result<()> {
        if data.len() > self.max_bytes {
            info!(
                service = %self.service,
                bytes = data.len(),
                max_bytes = self.max_bytes,
                "weights larger than max_bytes: growing the shared-memory segment"
            );
            self.max_bytes = data.len();
        }
        let mut sample = self.publisher.loan_slice_uninit(data.len()).map_err(|e| {
            bus_error(
                &self.service,
                "loan sample",
                format!("{e} ({} bytes)", data.len()),
            )
        })?;
        *sample.user_header_mut() = version;
        let sample = sample.write_from_slice(data);
        let subscribers = sample
            .send()
            .map_err(|e| bus_error(&self.service, "publish", e))?;
        if let Err(e) = self.publisher.update_connections() {
            warn!(service = %self.service, version, error = %e, "weights publisher cannot connect to every subscriber");
        }
        debug!(service = %self.service, version, bytes = data.len(), subscribers, "weights published");
        Ok(())
    }

    /// The service name this publisher publishes on.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Receives weights versions from a service (an actor's end).
pub struct WeightsSubscriber {
    // Field order is drop order: port, service, node.
    subscriber: Subscriber<Svc, [u8], u64>,
    _factory: Factory,
    _node: Node<Svc>,
    service: String,
    last_version: Option<u64>,
}

impl std::fmt::Debug for WeightsSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WeightsSubscriber")
            .field("service", &self.service)
            .field("last_version", &self.last_version)
            .finish_non_exhaustive()
    }
}

impl WeightsSubscriber {
    /// Opens (or creates) the service and subscribes to it.
    pub fn open(service: &str) -> Result<Self> {
        let node = create_node(service)?;
        let factory = open_service(&node, service)?;
        let subscriber = factory.subscriber_builder().create().map_err(|e| {
            bus_error(
                service,
                "create subscriber",
                format!("{e} (at most {MAX_SUBSCRIBERS} subscribers per service)"),
            )
        })?;
        info!(service, "weights subscriber open");
        Ok(Self {
            subscriber,
            _factory: factory,
            _node: node,
            service: service.to_owned(),
            last_version: None,
        })
    }

    /// The newest weights received since the last call (older samples drained and
    /// dropped); `None` when nothing new arrived.
    pub fn try_latest(&mut self) -> Result<Option<Published>> {
        let mut latest: Option<Published> = None;
        let mut dropped = 0usize;
        // Only one sample may be borrowed at a time, so each is copied out before the
        // next is taken; the buffer of 1 per publisher keeps this to one copy per
        // publisher and call.
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| bus_error(&self.service, "receive", e))?
        {
            if latest.is_some() {
                dropped += 1;
            }
            latest = Some(Published {
                version: *sample.user_header(),
                data: sample.payload().to_vec(),
            });
        }
        if let Some(p) = &latest {
            if self.last_version.is_some_and(|last| p.version < last) {
                warn!(service = %self.service, version = p.version, previous = self.last_version, "weights version went backwards (learner restarted?)");
            }
            debug!(service = %self.service, version = p.version, bytes = p.data.len(), dropped, "weights received");
            self.last_version = Some(p.version);
        }
        Ok(latest)
    }

    /// The service name this subscriber listens on.
    pub fn service(&self) -> &str {
        &self.service
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Instant;

    const CHILD_TEST: &str = "weights_bus::tests::child_subscriber";
    const ENV_SERVICE: &str = "L2E_WEIGHTS_BUS_CHILD_SERVICE";
    const ENV_MIN_VERSION: &str = "L2E_WEIGHTS_BUS_CHILD_MIN_VERSION";
    const MB3: usize = 3 * 1024 * 1024;

    /// A service name no other test (or concurrent test run) uses.
    fn unique_service(tag: &str) -> String {
        static N: AtomicUsize = AtomicUsize::new(0);
        service_name(&format!(
            "test-{}-{}-{tag}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ))
    }

    /// FNV-1a 64: a checksum both processes compute the same way.
    fn checksum(data: &[u8]) -> u64 {
        use std::hash::Hasher;
        let mut h = fnv::FnvHasher::default();
        h.write(data);
        h.finish()
    }

    fn payload(version: u64, len: usize) -> Vec<u8> {
        let mut x = version.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect()
    }

    /// Polls until something arrives or `timeout` passes.
    fn wait_latest(sub: &mut WeightsSubscriber, timeout: Duration) -> Option<Published> {
        let start = Instant::now();
        loop {
            if let Some(p) = sub.try_latest().expect("try_latest") {
                return Some(p);
            }
            if start.elapsed() > timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn service_name_sanitises_run_name() {
        assert_eq!(service_name("run-1_a.b"), "l2e/run-1_a.b/weights");
        assert_eq!(service_name("my run/ü"), "l2e/my_run__/weights");
        assert_eq!(service_name(""), "l2e/_/weights");
        let long = service_name(&"x".repeat(1000));
        assert!(long.len() <= 255, "{}", long.len());
        for name in [service_name("a b/c\0d"), long] {
            ServiceName::new(&name).expect("iceoryx2 accepts the name");
        }
    }

    #[test]
    fn each_agent_has_its_own_service() {
        let base = unique_service("agents");
        assert_eq!(agent_service(&base, 0), base);
        let one = agent_service(&base, 1);
        assert_ne!(one, base);
        ServiceName::new(&agent_service(&service_name(&"x".repeat(1000)), 63))
            .expect("iceoryx2 accepts the longest agent name");
        let mut zero_sub = WeightsSubscriber::open(&base).expect("agent 0 subscriber");
        let mut one_sub = WeightsSubscriber::open(&one).expect("agent 1 subscriber");
        let mut one_pub = WeightsPublisher::open(&one, 1024).expect("agent 1 publisher");
        one_pub.publish(7, &payload(7, 100)).expect("publish");
        let got =
            wait_latest(&mut one_sub, Duration::from_secs(2)).expect("agent 1 gets its weights");
        assert_eq!(got.version, 7);
        assert_eq!(
            wait_latest(&mut zero_sub, Duration::from_millis(200)),
            None,
            "agent 1's weights reached agent 0"
        );
    }

    #[test]
    fn ends_are_send() {
        fn send<T: Send>() {}
        send::<WeightsPublisher>();
        send::<WeightsSubscriber>();
    }

    #[test]
    fn late_subscriber_gets_latest_then_new_versions() {
        let service = unique_service("history");
        let mut publisher = WeightsPublisher::open(&service, 4096).expect("publisher");
        let (v1, v2, v3) = (payload(1, 1000), payload(2, 2000), payload(3, 3000));
        publisher.publish(1, &v1).expect("publish v1");
        publisher.publish(2, &v2).expect("publish v2");

        // Opened after both publications: the history hands it v2 (only).
        let mut subscriber = WeightsSubscriber::open(&service).expect("subscriber");
        let got = wait_latest(&mut subscriber, Duration::from_secs(2)).expect("history sample");
        assert_eq!(got.version, 2);
        assert_eq!(got.data, v2);
        assert_eq!(subscriber.try_latest().expect("try_latest"), None);
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(subscriber.try_latest().expect("try_latest"), None);

        publisher.publish(3, &v3).expect("publish v3");
        let got = subscriber.try_latest().expect("try_latest").expect("v3");
        assert_eq!((got.version, got.data), (3, v3));
        assert_eq!(subscriber.try_latest().expect("try_latest"), None);
    }

    #[test]
    fn subscriber_first_and_older_versions_dropped() {
        let service = unique_service("order");
        let mut subscriber = WeightsSubscriber::open(&service).expect("subscriber");
        assert_eq!(subscriber.try_latest().expect("try_latest"), None);
        let mut publisher = WeightsPublisher::open(&service, 1024).expect("publisher");
        for v in 1..=5 {
            publisher.publish(v, &payload(v, 100)).expect("publish");
        }
        let got = subscriber
            .try_latest()
            .expect("try_latest")
            .expect("newest");
        assert_eq!((got.version, got.data), (5, payload(5, 100)));
        assert_eq!(subscriber.try_latest().expect("try_latest"), None);
    }

    #[test]
    fn payload_larger_than_max_bytes_grows() {
        let service = unique_service("grow");
        let mut publisher = WeightsPublisher::open(&service, 1024).expect("publisher");
        let mut subscriber = WeightsSubscriber::open(&service).expect("subscriber");
        let big = payload(7, 100_000);
        publisher
            .publish(7, &big)
            .expect("publish beyond max_bytes");
        let got = wait_latest(&mut subscriber, Duration::from_secs(2)).expect("grown sample");
        assert_eq!((got.version, got.data), (7, big));
    }

    #[test]
    fn publisher_moves_to_another_thread() {
        let service = unique_service("thread");
        let mut subscriber = WeightsSubscriber::open(&service).expect("subscriber");
        let mut publisher = WeightsPublisher::open(&service, 1024).expect("publisher");
        let publisher = std::thread::spawn(move || {
            publisher.publish(9, b"nine").expect("publish");
            publisher
        })
        .join()
        .expect("publisher thread");
        let got = std::thread::spawn(move || wait_latest(&mut subscriber, Duration::from_secs(2)))
            .join()
            .expect("subscriber thread");
        assert_eq!(
            got.map(|p| (p.version, p.data)),
            Some((9, b"nine".to_vec()))
        );
        drop(publisher);
    }

    /// Child half of the cross-process tests: run by the parent through
    /// `current_exe()`; does nothing unless the parent set the environment.
    #[test]
    #[ignore = "run by the cross_process_* tests in a child process"]
    fn child_subscriber() {
        let Ok(service) = std::env::var(ENV_SERVICE) else {
            return;
        };
        let min_version: u64 = std::env::var(ENV_MIN_VERSION)
            .expect("min version")
            .parse()
            .expect("min version is a number");
        let mut subscriber = WeightsSubscriber::open(&service).expect("child subscriber");
        println!("L2E_CHILD ready");
        let start = Instant::now();
        let mut last: Option<Published> = None;
        while start.elapsed() < Duration::from_secs(20) {
            if let Some(p) = subscriber.try_latest().expect("child try_latest") {
                last = Some(p);
            }
            if last.as_ref().is_some_and(|p| p.version >= min_version) {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        match last {
            Some(p) => println!(
                "L2E_CHILD version={} len={} checksum={}",
                p.version,
                p.data.len(),
                checksum(&p.data)
            ),
            None => println!("L2E_CHILD none"),
        }
    }

    struct Child {
        child: std::process::Child,
        lines: std::sync::mpsc::Receiver<String>,
    }

    impl Child {
        fn spawn(service: &str, min_version: u64) -> Self {
            let mut child = Command::new(std::env::current_exe().expect("current_exe"))
                .args(["--exact", CHILD_TEST, "--ignored", "--nocapture"])
                .env(ENV_SERVICE, service)
                .env(ENV_MIN_VERSION, min_version.to_string())
                .stdout(Stdio::piped())
                .spawn()
                .expect("spawn child test process");
            let stdout = child.stdout.take().expect("child stdout");
            let (tx, lines) = std::sync::mpsc::channel();
            std::thread::spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(|l| l.ok()) {
                    if let Some(rest) = line.strip_prefix("L2E_CHILD ") {
                        let _ = tx.send(rest.to_owned());
                    }
                }
            });
            Self { child, lines }
        }

        fn line(&self) -> String {
            self.lines
                .recv_timeout(Duration::from_secs(30))
                .expect("line from the child process")
        }

        fn finish(mut self) {
            let status = self.child.wait().expect("child exit");
            assert!(status.success(), "child process failed: {status}");
        }
    }

    fn expected(version: u64, data: &[u8]) -> String {
        format!(
            "version={version} len={} checksum={}",
            data.len(),
            checksum(data)
        )
    }

    #[test]
    fn cross_process_late_subscriber() {
        let service = unique_service("xproc-late");
        let mut publisher = WeightsPublisher::open(&service, MB3).expect("publisher");
        publisher.publish(1, &payload(1, MB3)).expect("publish v1");
        publisher.publish(2, &payload(2, MB3)).expect("publish v2");
        // The child opens after the publications and asks for version >= 2: history.
        let child = Child::spawn(&service, 2);
        assert_eq!(child.line(), "ready");
        let got = child.line();
        assert_eq!(got, expected(2, &payload(2, MB3)));
        child.finish();
    }

    #[test]
    fn cross_process_subscriber_gets_exact_latest() {
        let service = unique_service("xproc");
        let last = 4;
        let child = Child::spawn(&service, last);
        assert_eq!(child.line(), "ready");
        let mut publisher = WeightsPublisher::open(&service, MB3).expect("publisher");
        let payloads: Vec<Vec<u8>> = (1..=last).map(|v| payload(v, MB3)).collect();
        for (v, data) in (1..=last).zip(&payloads) {
            publisher.publish(v, data).expect("publish");
            std::thread::sleep(Duration::from_millis(20));
        }
        let got = child.line();
        assert_eq!(got, expected(last, &payloads[last as usize - 1]));
        child.finish();
    }
}
