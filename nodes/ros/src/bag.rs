//! Bags over DDS, as `ros2 bag play` and `ros2 bag record` do, on
//! scoop_bag: the player publishes a bag's topics with their recorded
//! timing and QoS; the recorder subscribes to discovered writers with the
//! QoS they offer and writes what arrives to MCAP. Messages travel as the
//! suite's own types (decoded from and encoded to CDR), so only the types
//! the suite knows can be played or recorded; others are skipped by name.

use std::collections::{BTreeMap, BTreeSet};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Publisher, QosProfile};
use scoop_bag::qos::{self as bag_qos, BagQos};
use scoop_bag::{cdr, Bag, BagError, BagWriter, TopicFilter};
use scoop_msgs::rosgraph_msgs::Clock;
use scoop_msgs::RosMessage;

use crate::clock::wall_ns;
use crate::names::topics;
use crate::node::{RosError, SuiteNode};
use crate::ShutdownSignal;

#[derive(Debug, thiserror::Error)]
pub enum BagIoError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error(transparent)]
    Ros(#[from] RosError),
    #[error("{0}")]
    Options(String),
}

/// The DDS profile of a recorded one.
pub fn qos_profile(q: &BagQos) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(match q.reliability {
            bag_qos::Reliability::Reliable => Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(500)),
            },
            bag_qos::Reliability::BestEffort => Reliability::BestEffort,
        })
        .durability(match q.durability {
            bag_qos::Durability::Volatile => Durability::Volatile,
            bag_qos::Durability::TransientLocal => Durability::TransientLocal,
        })
        .history(match q.history {
            bag_qos::History::KeepLast(n) => History::KeepLast { depth: n as usize },
            bag_qos::History::KeepAll => History::KeepAll,
        })
}

/// What the suite's publishers offer on `topic` where a bag records no
/// QoS: latched /tf_static, sensor data for the camera streams, rclpy's
/// default otherwise.
pub fn conventional_qos(topic: &str) -> BagQos {
    use bag_qos::{Durability as D, History as H, Reliability as R};
    match topic {
        topics::TF_STATIC => BagQos::new(R::Reliable, D::TransientLocal, H::KeepLast(1)),
        topics::COLOR_IMAGE
        | topics::DEPTH_IMAGE
        | topics::COLOR_CAMERA_INFO
        | topics::DEPTH_CAMERA_INFO => BagQos::new(R::BestEffort, D::Volatile, H::KeepLast(5)),
        _ => bag_qos::DEFAULT_QOS,
    }
}

/// Why a stored message was not published.
enum PublishFailure {
    /// The bytes are not the topic's type: the bag is damaged.
    Decode(cdr::CdrError),
    /// DDS did not take it (a full window of a reliable reader).
    Transport(String),
}

/// A publisher of one topic that takes CDR bytes.
trait CdrPublisher: Send + Sync {
    fn publish_cdr(&self, data: &[u8]) -> Result<(), PublishFailure>;
}

struct TypedPublisher<T: RosMessage>(Publisher<T>);

impl<T: RosMessage> CdrPublisher for TypedPublisher<T> {
    fn publish_cdr(&self, data: &[u8]) -> Result<(), PublishFailure> {
        let msg = cdr::decode::<T>(data).map_err(PublishFailure::Decode)?;
        self.0
            .publish(msg)
            .map_err(|e| PublishFailure::Transport(format!("{e:?}")))
    }
}

fn cdr_publisher(
    node: &mut SuiteNode,
    topic: &str,
    type_name: &str,
    qos: QosProfile,
) -> Result<Option<Box<dyn CdrPublisher>>, RosError> {
    macro_rules! try_type {
        ($ty:ty) => {
            if <$ty as RosMessage>::INTERFACE == "msg"
                && <$ty as RosMessage>::ros_type_name() == type_name
            {
                let publisher = node.publisher::<$ty>(topic, qos)?;
                return Ok(Some(Box::new(TypedPublisher(publisher))));
            }
        };
    }
    scoop_msgs::for_each_message_type!(try_type);
    Ok(None)
}

/// How to play a bag (`ros2 bag play`'s options).
#[derive(Clone, Debug)]
pub struct PlayOptions {
    /// Playback speed (2: twice as fast).
    pub rate: f64,
    /// Play again from the start until shut down.
    pub loop_playback: bool,
    pub topics: TopicFilter,
    /// s into the bag at which to start.
    pub start_offset_s: f64,
    /// Publish /clock at each message's recorded time (for nodes on
    /// use_sim_time).
    pub clock: bool,
    /// s to wait after the publishers exist, for subscribers to discover
    /// them, before the first message.
    pub delay_s: f64,
}

impl Default for PlayOptions {
    fn default() -> Self {
        Self {
            rate: 1.0,
            loop_playback: false,
            topics: TopicFilter::All,
            start_offset_s: 0.0,
            clock: false,
            delay_s: 1.0,
        }
    }
}

/// What a playback did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlayReport {
    /// Messages published per topic.
    pub published: BTreeMap<String, u64>,
    /// Topics not played, with why (a type the suite does not know).
    pub skipped: Vec<(String, String)>,
    /// Messages that could not be published, per topic.
    pub failed: BTreeMap<String, u64>,
    /// Times the bag was played through.
    pub passes: u32,
}

/// Publishes `bag` as recorded: each selected topic in the QoS its
/// recorded publishers offered (or the topic's convention), each message
/// at its recorded time scaled by `rate`, until the end (or, looping,
/// until `shutdown`). A topic selected by name must be in the bag with a
/// type the suite knows; with all topics, unknown types are skipped and
/// reported. A message that does not decode as its type fails the
/// playback with the topic and message index. Paces on a tokio worker
/// (`block_in_place`): call it on a multi-thread runtime, as every node and
/// the CLI run. With `clock` and `loop_playback`, /clock jumps back at each
/// pass; the suite's nodes on use_sim_time ignore that (SuiteClock only
/// runs forward), so a looped bag feeds them once per clock's worth.
pub async fn play(
    node: &mut SuiteNode,
    bag: &Bag,
    options: &PlayOptions,
    shutdown: &ShutdownSignal,
) -> Result<PlayReport, BagIoError> {
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(BagIoError::Options(format!(
            "rate {}: must be above 0",
            options.rate
        )));
    }
    if !(options.start_offset_s.is_finite() && options.start_offset_s >= 0.0) {
        return Err(BagIoError::Options(format!(
            "start offset {} s: must be 0 or more",
            options.start_offset_s
        )));
    }
    if let TopicFilter::Only(wanted) = &options.topics {
        let wanted: Vec<&str> = wanted.iter().map(String::as_str).collect();
        bag.require_topics(&wanted)?;
    }
    let mut report = PlayReport::default();
    let mut publishers: BTreeMap<String, Box<dyn CdrPublisher>> = BTreeMap::new();
    for topic in bag
        .topics()
        .iter()
        .filter(|t| options.topics.takes(&t.name))
    {
        if let Err(e) = bag.check_schema(&topic.name) {
            if matches!(options.topics, TopicFilter::Only(_)) {
                return Err(e.into());
            }
            log::warn!("not playing {}: {e}", topic.name);
            report.skipped.push((topic.name.clone(), e.to_string()));
            continue;
        }
        let qos = BagQos::for_playback(&topic.offered_qos, 10)
            .unwrap_or_else(|| conventional_qos(&topic.name));
        match cdr_publisher(node, &topic.name, &topic.type_name, qos_profile(&qos))? {
            Some(p) => {
                publishers.insert(topic.name.clone(), p);
            }
            None => {
                let why = format!(
                    "message type {} cannot be published by the suite",
                    topic.type_name
                );
                report.skipped.push((topic.name.clone(), why));
            }
        }
    }
    let clock = if options.clock {
        Some(node.publisher::<Clock>(topics::CLOCK, crate::qos::default_qos())?)
    } else {
        None
    };
    let selected = TopicFilter::Only(publishers.keys().cloned().collect::<BTreeSet<_>>());
    let Some((first, _)) = bag.time_span(&selected)? else {
        log::warn!(
            "{}: no messages on the topics to play",
            bag.path().display()
        );
        return Ok(report);
    };
    let start = first + (options.start_offset_s * 1e9) as u64;
    tokio::time::sleep(Duration::from_secs_f64(options.delay_s.max(0.0))).await;
    // Pacing sleeps in this thread: the node's spinner keeps running on
    // the runtime's other workers.
    tokio::task::block_in_place(|| -> Result<(), BagIoError> {
        loop {
            let began = Instant::now();
            let mut decode_error = None;
            bag.for_each(&selected, |m| {
                if m.log_time_ns < start {
                    return ControlFlow::Continue(());
                }
                let due = began
                    + Duration::from_secs_f64((m.log_time_ns - start) as f64 / 1e9 / options.rate);
                while Instant::now() < due {
                    if shutdown.is_requested() {
                        return ControlFlow::Break(());
                    }
                    std::thread::sleep((due - Instant::now()).min(Duration::from_millis(50)));
                }
                if shutdown.is_requested() {
                    return ControlFlow::Break(());
                }
                if let Some(clock) = &clock {
                    let t = m.log_time_ns;
                    let stamp = scoop_msgs::builtin_interfaces::Time {
                        sec: (t / 1_000_000_000) as i32,
                        nanosec: (t % 1_000_000_000) as u32,
                    };
                    let _ = clock.publish(Clock { clock: stamp });
                }
                let Some(publisher) = publishers.get(m.topic) else {
                    return ControlFlow::Continue(());
                };
                match publisher.publish_cdr(m.data) {
                    Ok(()) => *report.published.entry(m.topic.to_string()).or_insert(0) += 1,
                    Err(PublishFailure::Decode(e)) => {
                        decode_error = Some(m.error(bag.path(), e));
                        return ControlFlow::Break(());
                    }
                    Err(PublishFailure::Transport(reason)) => {
                        log::warn!("{}: message {} not published: {reason}", m.topic, m.index);
                        *report.failed.entry(m.topic.to_string()).or_insert(0) += 1;
                    }
                }
                ControlFlow::Continue(())
            })?;
            if let Some(e) = decode_error {
                return Err(e.into());
            }
            report.passes += 1;
            if !options.loop_playback || shutdown.is_requested() {
                return Ok(());
            }
        }
    })?;
    Ok(report)
}

/// A discovered DDS writer as the recorder sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscoveredWriter {
    /// ROS name (`/camera/color/image_raw`).
    pub topic: String,
    /// ROS type name (`sensor_msgs/msg/Image`).
    pub type_name: String,
    pub qos: BagQos,
}

/// The ROS topics of the writers discovered so far (services' and other
/// non-topic writers left out), with the QoS each offers. rosbag2 records
/// no history depth from discovery either: 10 is written for volatile
/// topics, 1 for transient-local.
pub fn discovered_writers(node: &SuiteNode) -> Vec<DiscoveredWriter> {
    use ros2_client::dds::rustdds::policy;
    node.context()
        .domain_participant()
        .discovered_writers()
        .iter()
        .filter_map(|w| {
            let data = &w.publication_topic_data;
            let topic = ros_topic_name(&data.topic_name)?;
            let type_name = ros_type_name(&data.type_name)?;
            let reliable = matches!(data.reliability, Some(policy::Reliability::Reliable { .. }));
            let latched = matches!(
                data.durability,
                Some(
                    policy::Durability::TransientLocal
                        | policy::Durability::Transient
                        | policy::Durability::Persistent
                )
            );
            Some(DiscoveredWriter {
                topic,
                type_name,
                qos: BagQos::new(
                    if reliable {
                        bag_qos::Reliability::Reliable
                    } else {
                        bag_qos::Reliability::BestEffort
                    },
                    if latched {
                        bag_qos::Durability::TransientLocal
                    } else {
                        bag_qos::Durability::Volatile
                    },
                    bag_qos::History::KeepLast(if latched { 1 } else { 10 }),
                ),
            })
        })
        .collect()
}

/// `rt/camera/color/image_raw` -> `/camera/color/image_raw`; service
/// (`rq/`, `rr/`) and other DDS topics give None.
pub fn ros_topic_name(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|t| format!("/{t}"))
}

/// `sensor_msgs::msg::dds_::Image_` -> `sensor_msgs/msg/Image`.
pub fn ros_type_name(dds: &str) -> Option<String> {
    let mut parts = dds.split("::");
    let (package, kind, dds_, name) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if dds_ != "dds_" || parts.next().is_some() {
        return None;
    }
    Some(format!("{package}/{kind}/{}", name.strip_suffix('_')?))
}

/// What to record.
#[derive(Clone, Debug, Default)]
pub struct RecordOptions {
    /// Topics by name (recorded once a writer of each is discovered), or
    /// all discovered topics of types the suite knows when None.
    pub topics: Option<Vec<String>>,
    /// Topics left out of an all-topics recording.
    pub exclude: Vec<String>,
}

/// What a recording did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordReport {
    pub recorded: BTreeMap<String, u64>,
    /// Discovered topics not recorded, with why.
    pub skipped: BTreeMap<String, String>,
}

type Received = (usize, u64, Vec<u8>);

fn spawn_subscriber(
    node: &mut SuiteNode,
    topic: &str,
    type_name: &str,
    qos: QosProfile,
    index: usize,
    tx: tokio::sync::mpsc::UnboundedSender<Received>,
) -> Result<Option<tokio::task::JoinHandle<()>>, RosError> {
    macro_rules! try_type {
        ($ty:ty) => {
            if <$ty as RosMessage>::INTERFACE == "msg"
                && <$ty as RosMessage>::ros_type_name() == type_name
            {
                let subscription = node.subscription::<$ty>(topic, qos)?;
                let topic = topic.to_string();
                return Ok(Some(tokio::spawn(async move {
                    loop {
                        match subscription.async_take().await {
                            Ok((msg, _)) => {
                                if tx.send((index, wall_ns(), cdr::encode(&msg))).is_err() {
                                    return;
                                }
                            }
                            Err(e) => {
                                log::warn!("recording {topic}: {e:?}");
                                tokio::time::sleep(Duration::from_millis(10)).await;
                            }
                        }
                    }
                })));
            }
        };
    }
    scoop_msgs::for_each_message_type!(try_type);
    Ok(None)
}

fn write_received(
    writer: &mut BagWriter,
    report: &mut RecordReport,
    topics: &[(String, scoop_bag::writer::TopicId)],
    (i, t, data): Received,
) -> Result<(), BagError> {
    let (name, id) = &topics[i];
    writer.write(*id, t, &data)?;
    *report.recorded.entry(name.clone()).or_insert(0) += 1;
    Ok(())
}

/// Records into `writer` until `shutdown`: every 0.5 s the discovered
/// writers are looked at again, and each new topic selected is subscribed
/// to with the QoS its writers offer (reliable and transient-local only
/// where all of them are, so every writer matches), its offered profiles
/// written to the bag. Messages are written as they arrive, stamped with
/// the wall clock at receipt. Returns the report; `writer` is finished.
pub async fn record(
    node: &mut SuiteNode,
    mut writer: BagWriter,
    options: &RecordOptions,
    shutdown: &ShutdownSignal,
) -> Result<(RecordReport, scoop_bag::metadata::BagMetadata), BagIoError> {
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<Received>();
    let mut topics: Vec<(String, scoop_bag::writer::TopicId)> = vec![];
    let mut tasks = vec![];
    let mut report = RecordReport::default();
    let mut ticker = tokio::time::interval(Duration::from_millis(500));
    loop {
        tokio::select! {
            _ = shutdown.requested() => break,
            Some(received) = rx.recv() => write_received(&mut writer, &mut report, &topics, received)?,
            _ = ticker.tick() => {
                let mut by_topic: BTreeMap<String, (String, Vec<BagQos>)> = BTreeMap::new();
                for w in discovered_writers(node) {
                    let entry = by_topic.entry(w.topic.clone()).or_insert_with(|| (w.type_name.clone(), vec![]));
                    entry.1.push(w.qos);
                }
                for (topic, (type_name, offered)) in by_topic {
                    let wanted = match &options.topics {
                        Some(list) => list.contains(&topic),
                        None => !options.exclude.contains(&topic),
                    };
                    if !wanted || topics.iter().any(|(t, _)| *t == topic) || report.skipped.contains_key(&topic) {
                        continue;
                    }
                    if scoop_bag::definitions::definition(&type_name).is_none() {
                        let why = format!("message type {type_name} is not one the suite knows");
                        log::info!("not recording {topic}: {why}");
                        report.skipped.insert(topic, why);
                        continue;
                    }
                    let Some(mut qos) = BagQos::for_playback(&offered, 10) else { continue };
                    // Keep up with bursts (a latched history of results).
                    qos.history = bag_qos::History::KeepLast(100);
                    let index = topics.len();
                    let Some(task) = spawn_subscriber(node, &topic, &type_name, qos_profile(&qos), index, tx.clone())? else {
                        report.skipped.insert(topic, format!("message type {type_name} cannot be subscribed to"));
                        continue;
                    };
                    let id = writer.add_topic(&topic, &type_name, &offered)?;
                    log::info!("recording {topic} ({type_name})");
                    topics.push((topic, id));
                    tasks.push(task);
                }
            }
        }
    }
    for task in &tasks {
        task.abort();
    }
    drop(tx);
    while let Ok(received) = rx.try_recv() {
        write_received(&mut writer, &mut report, &topics, received)?;
    }
    if let Some(list) = &options.topics {
        for t in list.iter().filter(|t| !topics.iter().any(|(r, _)| r == *t)) {
            report
                .skipped
                .entry(t.clone())
                .or_insert_with(|| "no writer was discovered".into());
        }
    }
    let metadata = writer.finish()?;
    Ok((report, metadata))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_become_ros_names() {
        assert_eq!(
            ros_topic_name("rt/camera/color/image_raw").as_deref(),
            Some("/camera/color/image_raw")
        );
        assert_eq!(ros_topic_name("rq/scoop/measure_volumeRequest"), None);
        assert_eq!(
            ros_type_name("sensor_msgs::msg::dds_::Image_").as_deref(),
            Some("sensor_msgs/msg/Image")
        );
        assert_eq!(
            ros_type_name("scoop_msgs::action::dds_::RunEpisode_FeedbackMessage_").as_deref(),
            Some("scoop_msgs/action/RunEpisode_FeedbackMessage")
        );
        assert_eq!(ros_type_name("DCPSParticipant"), None);
    }

    #[test]
    fn conventions_where_a_bag_records_no_qos() {
        assert_eq!(
            conventional_qos(topics::TF_STATIC).durability,
            bag_qos::Durability::TransientLocal
        );
        assert_eq!(
            conventional_qos(topics::COLOR_IMAGE).reliability,
            bag_qos::Reliability::BestEffort
        );
        assert_eq!(conventional_qos(topics::RESULT), bag_qos::DEFAULT_QOS);
    }
}
