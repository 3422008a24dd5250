//! What every node does the same way: logging, the DDS domain, the node itself with its names,
//! publishers and subscriptions by resolved name, the spinner, and shutdown on SIGINT/SIGTERM.

use crate::args::{NodeArgs, RosArgs};
use crate::config::DdsConfig;
use crate::graph::Topic;
use crate::names::Names;
use anyhow::{bail, Context as _, Result};
use ros2_client::{
    Context, Message, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription,
};
use sextant_msgs::RosMessage;
use std::future::Future;
use std::sync::OnceLock;

/// Keep the memory of freed frame-sized buffers in the process (glibc's allocator): a node
/// allocates and frees a few frame-sized buffers per frame (the DDS sample, the decoded image,
/// the frame, the detector's label map; 2 MiB each at 1024²), and by default glibc hands each
/// one back to the kernel on free (above its mmap threshold, or by trimming the heap's top), so
/// the next frame's buffers are fresh pages, every 4 KiB page a fault: measured in the live
/// centroider at 10 Hz, page faults were 28 % of its CPU. Buffers up to 32 MiB (glibc's largest
/// mmap threshold: a 4096² 16-bit frame) now come from the heap and the heap keeps up to
/// 512 MiB of free memory at its top. Other allocators and platforms: nothing to do.
#[allow(unsafe_code)]
pub fn keep_frame_buffers() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::sync::Once;
        static ONCE: Once = Once::new();
        ONCE.call_once(|| {
            // SAFETY: mallopt only changes allocator parameters; called once, before the node's
            // threads start allocating frames.
            unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
                libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
            }
        });
    }
}

/// Start logging: `RUST_LOG` if set, else `--log-level` (default `info`) for Sextant with the
/// DDS stack's per-datagram chatter held back (`rustdds=error`, `ros2_client=warn`), and
/// `rustdds::discovery::discovery_db` off: ros2-client's spinner subscribes `/clock` as
/// `builtin_interfaces/Time` (the same bytes as `rosgraph_msgs/Clock`, the type ROS 2 uses and the
/// simulator publishes), and rustdds logs that type-name clash as an error on every discovery.
///
/// The logger also watches for the DDS stack's own event loops ending (see [`dds_failure`]).
pub fn init_logging(level: Option<&str>) {
    let level = level.unwrap_or("info").to_ascii_lowercase();
    let level = match level.as_str() {
        "fatal" => "error",
        l => l,
    };
    let default = format!("{level},rustdds=error,rustdds::discovery::discovery_db=off,ros2_client=warn,mio=warn");
    let env = env_logger::Env::default().default_filter_or(default);
    let inner = env_logger::Builder::from_env(env).format_timestamp_millis().build();
    // Errors always reach the watchdog, whatever the filter lets through to the output.
    let max = inner.filter().max(log::LevelFilter::Error);
    if log::set_boxed_logger(Box::new(DdsWatchdog { inner })).is_ok() {
        log::set_max_level(max);
    }
}

/// The wall clock as a ROS stamp (ns since the Unix epoch; the epoch itself if the clock is set
/// before it): the stamp of what is not tied to a frame (diagnostics, the static mount).
pub fn wall_stamp() -> sextant_msgs::builtin_interfaces::Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    sextant_msgs::builtin_interfaces::Time::from_nanos(d.as_nanos() as i64)
}

static DDS_FAILURE: OnceLock<String> = OnceLock::new();

/// Why the DDS stack stopped working, if it did: rustdds 0.15 ends its event loop (and its
/// discovery loop) on any error from `poll`, including the `EINTR` that Linux returns from
/// `epoll_wait` after the process was stopped and continued (SIGSTOP/SIGCONT, e.g. Ctrl-Z then
/// `fg`). The node then receives nothing more, so rather than hang silently it shuts down and
/// exits with this error ([`exit_code`]).
pub fn dds_failure() -> Option<&'static str> {
    DDS_FAILURE.get().map(String::as_str)
}

/// Whether a log record says a rustdds event loop ended.
fn is_dds_loop_failure(target: &str, message: &str) -> bool {
    (target.starts_with("rustdds::rtps::dp_event_loop") && message.contains("dp_event_loop poll failed"))
        || (target.starts_with("rustdds::discovery") && message.contains("Failed in waiting of poll"))
}

/// env_logger, plus the watch for [`dds_failure`].
struct DdsWatchdog {
    inner: env_logger::Logger,
}

impl log::Log for DdsWatchdog {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() == log::Level::Error || self.inner.enabled(metadata)
    }

    fn log(&self, record: &log::Record) {
        if record.level() == log::Level::Error && DDS_FAILURE.get().is_none() {
            let message = record.args().to_string();
            if is_dds_loop_failure(record.target(), &message) {
                let why = format!(
                    "a DDS event loop stopped ({message}); rustdds ends its loops on an interrupted \
                     poll, which stopping and continuing the process (SIGSTOP/SIGCONT, Ctrl-Z) \
                     causes, and the node would go deaf: restart it"
                );
                if DDS_FAILURE.set(why).is_ok() {
                    if let Some(s) = SHUTDOWN.get() {
                        s.trigger();
                    }
                }
            }
        }
        self.inner.log(record);
    }

    fn flush(&self) {
        self.inner.flush();
    }
}

/// The DDS domain: `ROS_DOMAIN_ID` (0–232; unset or empty is 0). ros2-client does not read it.
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => {
            let id: u16 = s.trim().parse().with_context(|| format!("ROS_DOMAIN_ID='{s}' is not a number"))?;
            if id > 232 {
                bail!("ROS_DOMAIN_ID={id} is out of range (0-232)");
            }
            Ok(id)
        }
        _ => Ok(0),
    }
}

/// A shutdown signal: set by SIGINT/SIGTERM (or [`Shutdown::trigger`]), awaited by the loops.
#[derive(Clone, Debug)]
pub struct Shutdown {
    sender: smol::channel::Sender<()>,
    receiver: smol::channel::Receiver<()>,
    handler_installed: bool,
}

static SHUTDOWN: OnceLock<Shutdown> = OnceLock::new();

impl Shutdown {
    /// The process-wide signal, with the SIGINT/SIGTERM handler installed on first use.
    pub fn global() -> Shutdown {
        SHUTDOWN
            .get_or_init(|| {
                let (sender, receiver) = smol::channel::bounded(1);
                let mut s = Shutdown { sender, receiver, handler_installed: false };
                let handler = s.clone();
                match ctrlc::set_handler(move || {
                    log::info!("signal received: shutting down");
                    handler.trigger();
                }) {
                    Ok(()) => s.handler_installed = true,
                    Err(e) => log::warn!("could not install the SIGINT/SIGTERM handler: {e}"),
                }
                s
            })
            .clone()
    }

    /// Run `f` (which starts the DDS stack's threads) with SIGINT/SIGTERM blocked in the calling
    /// thread, so the threads it starts inherit the block and the signals go to the other
    /// threads (the handler's, the caller's). rustdds ends its event loop on an interrupted
    /// `poll`, so a signal landing in one of its threads would stop DDS (see [`dds_failure`]).
    /// The caller's mask is restored afterwards, so processes it starts later get its mask, not
    /// the block. Without the handler installed, `f` just runs.
    pub fn shielded<T>(&self, f: impl FnOnce() -> T) -> T {
        use nix::sys::signal::{SigSet, Signal};
        if !self.handler_installed {
            return f();
        }
        let mut set = SigSet::empty();
        set.add(Signal::SIGINT);
        set.add(Signal::SIGTERM);
        let before = match set.thread_swap_mask(nix::sys::signal::SigmaskHow::SIG_BLOCK) {
            Ok(m) => m,
            Err(e) => {
                log::warn!("could not block SIGINT/SIGTERM in the DDS threads: {e}");
                return f();
            }
        };
        let out = f();
        if let Err(e) = before.thread_set_mask() {
            log::warn!("could not restore the signal mask: {e}");
        }
        out
    }

    /// Ask every loop to stop.
    pub fn trigger(&self) {
        self.sender.close();
    }

    /// Whether shutdown was asked for.
    pub fn requested(&self) -> bool {
        self.sender.is_closed()
    }

    /// Resolves when shutdown is asked for.
    pub async fn wait(&self) {
        let _ = self.receiver.recv().await;
    }

    /// `f`'s output, or `None` if shutdown comes first.
    pub async fn race<F: Future>(&self, f: F) -> Option<F::Output> {
        smol::future::or(async { Some(f.await) }, async {
            self.wait().await;
            None
        })
        .await
    }

    /// Sleep for `d` unless shutdown comes first (then `false`).
    pub async fn sleep(&self, d: std::time::Duration) -> bool {
        self.race(smol::Timer::after(d)).await.is_some()
    }
}

/// A running node: the ros2-client node with its names and a spinner thread (parameter services
/// and discovery run there).
pub struct RosNode {
    /// The node.
    pub node: Node,
    /// Names and remaps.
    pub names: Names,
    /// The DDS domain.
    pub domain_id: u16,
    /// The shutdown signal.
    pub shutdown: Shutdown,
    /// The DDS context (for discovery queries).
    pub context: Context,
}

/// Names of a node called `default_name` unless `-r __node:=` says otherwise.
pub fn names_from_args(ros: &RosArgs, default_name: &str) -> Result<Names> {
    let node = ros.node_name.clone().unwrap_or_else(|| default_name.to_string());
    let ns = ros.namespace.clone().unwrap_or_else(|| "/".to_string());
    let remaps = ros
        .remaps
        .iter()
        .filter(|(n, _, _)| n.as_deref().is_none_or(|n| n == node))
        .map(|(_, f, t)| (f.clone(), t.clone()))
        .collect();
    Names::new(&ns, &node, remaps)
}

/// Parse the process arguments; print usage and exit on `--help`.
pub fn parse_args(name: &str, about: &str) -> Result<NodeArgs> {
    let args = NodeArgs::parse(std::env::args().skip(1))?;
    if args.help {
        print!("{}", NodeArgs::usage(name, about));
        std::process::exit(0);
    }
    Ok(args)
}

impl RosNode {
    /// Join the DDS domain and create the node (with parameter services), then start its spinner,
    /// with the default DDS settings.
    pub fn start(names: Names, options: NodeOptions) -> Result<RosNode> {
        Self::start_with(names, options, &DdsConfig::default())
    }

    /// [`RosNode::start`] with the node's DDS settings (`dds.*`).
    pub fn start_with(names: Names, options: NodeOptions, dds: &DdsConfig) -> Result<RosNode> {
        Self::start_in_domain_with(names, options, domain_id()?, dds)
    }

    /// [`RosNode::start`] on an explicit domain (tests run graphs side by side on separate ones).
    pub fn start_in_domain(names: Names, options: NodeOptions, domain_id: u16) -> Result<RosNode> {
        Self::start_in_domain_with(names, options, domain_id, &DdsConfig::default())
    }

    /// [`RosNode::start_in_domain`] with the node's DDS settings.
    pub fn start_in_domain_with(
        names: Names,
        options: NodeOptions,
        domain_id: u16,
        dds: &DdsConfig,
    ) -> Result<RosNode> {
        keep_frame_buffers();
        if std::env::var_os("ROS_DISTRO").is_none() {
            // ros2-client checks it against the distribution it was built for and warns otherwise.
            std::env::set_var("ROS_DISTRO", "jazzy");
        }
        let shutdown = Shutdown::global();
        let pacing = send_rate_limit(dds);
        let context = shutdown
            .shielded(|| {
                let participant = rustdds::DomainParticipantBuilder::new(domain_id).send_rate_limit(pacing).build()?;
                Context::from_domain_participant(participant)
            })
            .context("joining the DDS domain (on a shared machine, run inside launch-scripts/isolated)")?;
        let node_name = NodeName::new(&names.namespace, &names.node)
            .map_err(|e| anyhow::anyhow!("node name {}: {e:?}", names.fully_qualified()))?;
        let mut node = context.new_node(node_name, options.enable_rosout(true)).context("creating the node")?;
        let context = context.clone();
        let spinner = node.spinner().context("starting the spinner")?;
        std::thread::Builder::new()
            .name("spinner".into())
            .spawn(move || {
                if let Err(e) = smol::block_on(spinner.spin()) {
                    log::error!("spinner stopped: {e:?}");
                }
            })
            .context("spawning the spinner thread")?;
        log::info!("{} up on DDS domain {domain_id}", names.fully_qualified());
        Ok(RosNode { node, names, domain_id, shutdown, context })
    }

    fn topic<M: RosMessage>(&mut self, name: &str, qos: &QosProfile) -> Result<(rustdds::Topic, String)> {
        let resolved = self.names.resolve(name)?;
        let ros_name = Name::parse(&resolved).map_err(|e| anyhow::anyhow!("topic {resolved}: {e:?}"))?;
        let topic = self
            .node
            .create_topic(&ros_name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
            .with_context(|| format!("creating topic {resolved}"))?;
        Ok((topic, resolved))
    }

    /// A publisher on a topic of the graph, with the graph's QoS. Errors if `M` is not the
    /// topic's type (a mismatch would otherwise be silence).
    pub fn publisher_on<M: RosMessage + Message>(&mut self, topic: &Topic) -> Result<Publisher<M>> {
        check_type::<M>(topic)?;
        self.publisher(topic.name, topic.qos())
    }

    /// A subscription to a topic of the graph, with the graph's QoS.
    pub fn subscribe_to<M: RosMessage + Message + 'static>(&mut self, topic: &Topic) -> Result<Subscription<M>> {
        self.subscribe_with::<M>(topic, topic.qos())
    }

    /// A subscription to a topic of the graph with a reader QoS of the caller's (the live
    /// centroider's best-effort image reader).
    pub fn subscribe_with<M: RosMessage + Message + 'static>(
        &mut self,
        topic: &Topic,
        qos: QosProfile,
    ) -> Result<Subscription<M>> {
        check_type::<M>(topic)?;
        self.subscription(topic.name, qos)
    }

    /// A subscription to a graph topic under another namespace prefix (`/alg/iwcog` +
    /// `star_tracker/stars`; the Rerun bridge follows every chain).
    pub fn subscribe_under<M: RosMessage + Message + 'static>(
        &mut self,
        prefix: &str,
        topic: &Topic,
    ) -> Result<Subscription<M>> {
        check_type::<M>(topic)?;
        self.subscription(&topic.under(prefix), topic.qos())
    }

    /// A publisher of `M` on `name` (resolved and remapped).
    pub fn publisher<M: RosMessage + Message>(&mut self, name: &str, qos: QosProfile) -> Result<Publisher<M>> {
        let (topic, resolved) = self.topic::<M>(name, &qos)?;
        log::debug!("publishing {} on {resolved}", M::ros_name());
        self.node.create_publisher(&topic, None).with_context(|| format!("publisher on {resolved}"))
    }

    /// A subscription to `M` on `name` (resolved and remapped).
    pub fn subscription<M: RosMessage + Message + 'static>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>> {
        let (topic, resolved) = self.topic::<M>(name, &qos)?;
        log::debug!("subscribing {} on {resolved}", M::ros_name());
        self.node.create_subscription(&topic, None).with_context(|| format!("subscription on {resolved}"))
    }
}

/// The rustdds rate limit of the DDS settings (`None`: unpaced).
pub fn send_rate_limit(dds: &DdsConfig) -> Option<rustdds::SendRateLimit> {
    (dds.send_rate_mb_s > 0.0).then(|| {
        let limit =
            rustdds::SendRateLimit::new((dds.send_rate_mb_s * 1e6) as u64, (dds.send_burst_kib * 1024.0) as usize);
        if dds.pace_rustdds_readers {
            limit
        } else {
            limit.applied(rustdds::PacedWhen::OtherImplementationReaders)
        }
    })
}

fn check_type<M: RosMessage>(topic: &Topic) -> Result<()> {
    if M::ros_name() != topic.ty.ros_name() {
        bail!("topic {} carries {}, not {} (nodes/src/graph.rs)", topic.name, topic.ty.ros_name(), M::ros_name());
    }
    Ok(())
}

impl Drop for RosNode {
    /// The DDS stack logs harmless errors while its threads wind down; the node's own last words
    /// (its summary) come before this.
    fn drop(&mut self) {
        log::set_max_level(log::LevelFilter::Off);
    }
}

/// How often [`next`] looks for a sample the reader's waker did not announce.
pub const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_millis(2);

/// Frames lost before they reached the node, from gaps in each publisher's sequence numbers
/// (DDS drops the oldest samples of a reader that falls more than its history depth behind, and
/// a best-effort reader the samples it did not receive whole).
/// The first sample of a publisher starts its count: what it sent before the match is not lost.
#[derive(Clone, Debug, Default)]
pub struct SequenceGaps<K> {
    last: std::collections::HashMap<K, i64>,
}

impl<K: std::hash::Hash + Eq> SequenceGaps<K> {
    /// Note sample `seq` of `publisher`; returns how many of its samples went missing just before
    /// it, or `None` if it was seen already (a new reader on the same writer can be sent samples
    /// an earlier one got: skip them). A restarted publisher has a new GID, so a new count.
    pub fn observe(&mut self, publisher: K, seq: i64) -> Option<u64> {
        let missing = match self.last.get(&publisher) {
            Some(&prev) if seq <= prev => return None,
            Some(&prev) => (seq - prev - 1) as u64,
            None => 0,
        };
        self.last.insert(publisher, seq);
        Some(missing)
    }
}

/// The next sample of `sub`, or `None` at shutdown. It waits on the subscription's async stream
/// and also looks every [`POLL_INTERVAL`], so a sample never waits for a wake-up that does not
/// come (belt and braces: the latency tails measured in docs/benchmarks.md are the VM's stalls,
/// with or without the poll).
pub async fn next<M: Message + RosMessage + 'static>(
    sub: &Subscription<M>,
    shutdown: &Shutdown,
) -> Option<ros2_client::ReadResult<(M, ros2_client::MessageInfo)>> {
    loop {
        match sub.take() {
            Ok(Some(m)) => return Some(Ok(m)),
            Ok(None) => {}
            Err(e) => return Some(Err(e)),
        }
        let waited = smol::future::or(async { Some(sub.async_take().await) }, async {
            smol::Timer::after(POLL_INTERVAL).await;
            None
        });
        match shutdown.race(waited).await {
            None => return None,
            Some(Some(r)) => return Some(r),
            Some(None) => {}
        }
    }
}

/// A binary's exit: status 0, or the error with its causes on stderr (`NAME: error: ...`) and 1.
pub fn exit_code(name: &str, result: Result<()>) -> std::process::ExitCode {
    match (result, dds_failure()) {
        (Ok(()), None) => std::process::ExitCode::SUCCESS,
        (Err(e), _) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
        (Ok(()), Some(why)) => {
            eprintln!("{name}: error: {why}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Publish, logging (not propagating) a failure: a full send window must not stop a node.
pub fn publish_or_log<M: Message + RosMessage>(publisher: &Publisher<M>, msg: M, what: &str) {
    if let Err(e) = publisher.publish(msg) {
        log::warn!("publishing {what} failed: {e}");
    }
}

/// Feed every queued gyro sample (`imu`) to `take` (a centroider's or estimator's `set_gyro`):
/// [`drain_samples`].
pub fn drain_gyro(
    sub: &Subscription<sextant_msgs::sensor_msgs::Imu>,
    refused: &mut u64,
    take: impl FnMut(&sextant_msgs::sensor_msgs::Imu) -> Result<bool>,
) {
    drain_samples(sub, "imu sample", refused, take)
}

/// Feed every queued sample of `sub` (gyro rates, orbit states) to `take`. Refused samples are
/// counted in `refused` and logged with their reason: the first, then every 100th, so a source
/// publishing in the wrong frame at 100 Hz does not flood the log.
pub fn drain_samples<M: Message + RosMessage, T>(
    sub: &Subscription<M>,
    what: &str,
    refused: &mut u64,
    mut take: impl FnMut(&M) -> Result<T>,
) {
    loop {
        match sub.take() {
            Ok(Some((m, _))) => {
                if let Err(e) = take(&m) {
                    *refused += 1;
                    if *refused == 1 || *refused % 100 == 0 {
                        log::warn!("{what} refused ({refused} so far): {e:#}");
                    }
                }
            }
            Ok(None) => break,
            Err(e) => {
                *refused += 1;
                log::warn!("skipping an unreadable {what}: {e:?}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{check_type, is_dds_loop_failure, SequenceGaps};

    #[test]
    fn a_graph_topic_refuses_another_message_type() {
        use sextant_msgs::sensor_msgs::Image;
        use sextant_msgs::sextant::StarObservations;
        assert!(check_type::<StarObservations>(&crate::graph::STARS).is_ok());
        let e = check_type::<Image>(&crate::graph::STARS).unwrap_err().to_string();
        assert!(e.contains("carries sextant_msgs/msg/StarObservations, not sensor_msgs/msg/Image"), "{e}");
    }

    #[test]
    fn sequence_gaps_count_missing_samples_per_publisher() {
        let mut g = SequenceGaps::default();
        assert_eq!(g.observe('a', 5), Some(0), "samples before the first one seen are not lost");
        assert_eq!(g.observe('a', 6), Some(0));
        assert_eq!(g.observe('b', 1), Some(0));
        assert_eq!(g.observe('a', 9), Some(2));
        assert_eq!(g.observe('b', 2), Some(0));
        assert_eq!(g.observe('a', 8), None, "seen already (or older than the newest): a repeat");
        assert_eq!(g.observe('a', 9), None);
        assert_eq!(g.observe('a', 11), Some(1), "a repeat does not disturb the count");
    }

    #[test]
    fn recognises_the_two_rustdds_loop_failures_only() {
        let eintr = "Os { code: 4, kind: Interrupted, message: \"Interrupted system call\" }";
        assert!(is_dds_loop_failure("rustdds::rtps::dp_event_loop", &format!("dp_event_loop poll failed: {eintr}")));
        assert!(is_dds_loop_failure(
            "rustdds::discovery::discovery",
            &format!("Failed in waiting of poll in discovery. {eintr}")
        ));
        assert!(!is_dds_loop_failure("rustdds::dds::pubsub", "Cannot remove Reader GUID"));
        assert!(!is_dds_loop_failure("centroider", "dp_event_loop poll failed"));
    }
}
