//! `scoop bag`: rosbag2 bags without a ROS install (scoop_bag), played and
//! recorded over DDS (scoop_ros::bag).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use scoop_bag::{Bag, BagWriter, TopicFilter};
use scoop_ros::bag::{play, record, PlayOptions, RecordOptions};
use scoop_ros::runner::NodeRuntime;

#[derive(Subcommand)]
pub enum BagCommand {
    /// A bag's storage, time span and topics (type, count, QoS), like `ros2 bag info`.
    Info { bag: PathBuf },
    /// Publish a bag's topics over DDS with their recorded timing, like `ros2 bag play`.
    Play {
        /// A bag folder (metadata.yaml + .mcap or .db3 files), or one .mcap / .db3 file.
        bag: PathBuf,
        /// Playback speed factor.
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Play again from the start until SIGINT / SIGTERM.
        #[arg(long = "loop")]
        loop_playback: bool,
        /// Only these topics (default: every topic of a type the suite knows).
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// s into the bag to start at.
        #[arg(long, default_value_t = 0.0)]
        start_offset: f64,
        /// Publish /clock at each message's recorded time.
        #[arg(long)]
        clock: bool,
        /// s to wait for subscribers to discover the publishers first.
        #[arg(long, default_value_t = 1.0)]
        delay: f64,
    },
    /// Record topics from DDS into an MCAP bag folder, like `ros2 bag record`.
    Record {
        /// The bag folder to create.
        #[arg(long, short = 'o')]
        out: PathBuf,
        /// Topics to record (default: every discovered topic of a type the suite knows).
        topics: Vec<String>,
        /// Topics left out when recording all.
        #[arg(long, value_delimiter = ',')]
        exclude: Vec<String>,
        /// Stop after this many seconds (default: at SIGINT / SIGTERM).
        #[arg(long)]
        duration: Option<f64>,
    },
}

pub fn run(command: BagCommand) -> Result<()> {
    match command {
        BagCommand::Info { bag } => {
            let bag = Bag::open(&bag)?;
            print!("{}", info(&bag)?);
            Ok(())
        }
        BagCommand::Play {
            bag,
            rate,
            loop_playback,
            topics,
            start_offset,
            clock,
            delay,
        } => {
            let bag = Bag::open(&bag)?;
            let options = PlayOptions {
                rate,
                loop_playback,
                topics: if topics.is_empty() {
                    TopicFilter::All
                } else {
                    TopicFilter::only(topics)
                },
                start_offset_s: start_offset,
                clock,
                delay_s: delay,
            };
            crate::runtime()?.block_on(async move {
                let name = format!("scoop_bag_player_{}", std::process::id());
                let mut rt = NodeRuntime::start("/", &name, false)?;
                let outcome = play(&mut rt.node, &bag, &options, &rt.shutdown).await;
                rt.finish().await;
                let report =
                    outcome.with_context(|| format!("playing {}", bag.path().display()))?;
                for (topic, n) in &report.published {
                    log::info!("{topic}: {n} messages");
                }
                for (topic, why) in &report.skipped {
                    log::warn!("{topic} not played: {why}");
                }
                let published: u64 = report.published.values().sum();
                println!(
                    "played {published} messages on {} topics",
                    report.published.len()
                );
                Ok(())
            })
        }
        BagCommand::Record {
            out,
            topics,
            exclude,
            duration,
        } => {
            let writer = BagWriter::create(&out)?;
            let options = RecordOptions {
                topics: (!topics.is_empty()).then_some(topics),
                exclude,
            };
            crate::runtime()?.block_on(async move {
                let name = format!("scoop_bag_recorder_{}", std::process::id());
                let mut rt = NodeRuntime::start("/", &name, false)?;
                rt.stop_after(duration);
                let outcome = record(&mut rt.node, writer, &options, &rt.shutdown).await;
                rt.finish().await;
                let (report, metadata) =
                    outcome.with_context(|| format!("recording {}", out.display()))?;
                for (topic, why) in &report.skipped {
                    log::info!("{topic} not recorded: {why}");
                }
                println!(
                    "recorded {} messages on {} topics into {}",
                    metadata.message_count,
                    report.recorded.len(),
                    out.display()
                );
                Ok(())
            })
        }
    }
}

/// `ros2 bag info`'s summary.
pub fn info(bag: &Bag) -> Result<String> {
    use std::fmt::Write;
    let mut out = String::new();
    let span = bag.time_span(&TopicFilter::All)?;
    let (start, end) = span.unwrap_or((0, 0));
    writeln!(out, "Files:     {}", bag.path().display())?;
    writeln!(out, "Storage:   {:?}", bag.storage())?;
    writeln!(out, "Duration:  {:.3} s", (end - start) as f64 / 1e9)?;
    writeln!(out, "Start:     {start} ns")?;
    writeln!(
        out,
        "Messages:  {}",
        bag.topics().iter().map(|t| t.message_count).sum::<u64>()
    )?;
    writeln!(out, "Topics:")?;
    for t in bag.topics() {
        let qos: Vec<String> = t
            .offered_qos
            .iter()
            .map(|q| format!("{:?}/{:?}/{:?}", q.reliability, q.durability, q.history))
            .collect();
        writeln!(
            out,
            "  {} | {} | {} messages | {} | {}",
            t.name,
            t.type_name,
            t.message_count,
            t.serialization_format,
            if qos.is_empty() {
                "no QoS recorded".into()
            } else {
                qos.join(", ")
            }
        )?;
    }
    Ok(out)
}
