//! `scoop`: the suite's one command-line entry point. Each subcommand wires
//! configuration and ROS topics to library calls; the logic lives in the
//! library crates.

mod arm;
mod bag;
mod episode;
mod learn;
mod view;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use scoop_core::{ActionGrid, ScoopConfig};
use scoop_ros::names::topics;
use scoop_ros::{convert, echo, qos, ParamFile, RosEnvironment, ShutdownSignal, SuiteNode};

#[derive(Parser)]
#[command(name = "scoop", version, about = "kCMD adaptive scooping suite")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Load and validate the shared scooping parameters, and summarise them.
    Config(ConfigArgs),
    /// Write every action of the grid as CSV (index, x, y, yaw, depth, stiffness, gains).
    Grid {
        #[command(flatten)]
        config: ConfigArgs,
        /// Output file; `-` for standard output.
        #[arg(long, default_value = "-")]
        csv: String,
    },
    /// List the message types the suite speaks (for `scoop echo --type`).
    Interfaces,
    /// Print messages on a topic as JSON, like `ros2 topic echo`.
    Echo {
        topic: String,
        /// ROS type name, e.g. scoop_msgs/msg/ScoopAction.
        #[arg(long = "type")]
        type_name: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<usize>,
        #[arg(long, value_enum, default_value_t = QosChoice::Default)]
        qos: QosChoice,
        /// Print long arrays in full.
        #[arg(long)]
        full: bool,
        /// Give up after this many seconds.
        #[arg(long)]
        timeout: Option<f64>,
    },
    /// Scoop datasets: generate with the paper's protocol, report statistics.
    #[command(subcommand)]
    Dataset(DatasetCommand),
    /// Simulator tools.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Benchmarks that write a report.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Train a volume model (kCMD or a baseline) into a checkpoint.
    Train(learn::TrainArgs),
    /// The paper's simulated experiments, as Markdown + CSV + PNG reports.
    #[command(subcommand)]
    Eval(learn::EvalCommand),
    /// Feasibility verdict for every grid action on a platform (IK along the
    /// tool path, joint limits, arm and scoop clear of the tray); writes a Markdown report.
    Reachability {
        #[command(flatten)]
        config: ConfigArgs,
        /// Platform file (arm, base pose, tray, controller topics).
        #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
        platform: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Plan one grid action on a platform and run it through the controller
    /// node (ExecuteScoop), printing feedback and the result.
    Execute(arm::ExecuteArgs),
    /// Run one adaptive episode through the planner node (RunEpisode),
    /// printing each attempt and the per-attempt table.
    Episode(episode::EpisodeArgs),
    /// A live Foxglove view of the node suite's episodes (WebSocket server
    /// for Foxglove, MCAP per episode): what the robot saw, the tray map,
    /// the score map, the chosen scoop and path, the scoop tip, the results.
    View(view::BridgeArgs),
    /// The volume node's calibration.
    #[command(subcommand)]
    Volume(VolumeCommand),
    /// Sinkhorn divergences between the training tasks (kCMD's split metric), as CSV.
    Distances {
        #[arg(long, default_value = "data/sim")]
        data: PathBuf,
        #[arg(long, default_value = "config/model.yaml")]
        config: PathBuf,
        #[arg(long, default_value = "reports/eval/task_distances.csv")]
        out: PathBuf,
    },
    /// rosbag2 bags (MCAP, sqlite3): info, play and record over DDS.
    #[command(subcommand)]
    Bag(bag::BagCommand),
    /// Publish the action grid (latched) on /scoop/action_grid.
    PublishGrid {
        #[command(flatten)]
        config: ConfigArgs,
        /// Stop after this many seconds (default: until SIGINT / SIGTERM).
        #[arg(long)]
        seconds: Option<f64>,
    },
}

#[derive(Subcommand)]
enum VolumeCommand {
    /// Move the arm, scoop empty, to the measurement pose and record the
    /// scoop camera's image of it (the volume node measures against it).
    Calibrate(episode::CalibrateArgs),
}

#[derive(Subcommand)]
enum DatasetCommand {
    /// Generate train / test / OWLAT splits on the simulator.
    Generate {
        /// Output folder (manifest.json + <split>.safetensors).
        #[arg(long, default_value = "data/sim")]
        out: PathBuf,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Comma-separated splits.
        #[arg(long, default_value = "train,test,owlat", value_delimiter = ',')]
        splits: Vec<String>,
        /// Scoops per terrain (the paper: 100).
        #[arg(long, default_value_t = 100)]
        scoops: usize,
        /// Folder with materials.yaml, sim.yaml, perception.yaml, scoop.yaml, terrains/.
        #[arg(long, default_value = "config")]
        config: PathBuf,
        /// Ablation: training scoops each from the initial terrain, as
        /// test scoops are, instead of on the evolving terrain.
        #[arg(long)]
        fresh_train_terrain: bool,
        /// Ablation: training scoops in groups of this many that sweep the
        /// same ground (one drag direction, starts within
        /// --train-group-spread of the group's first); 1 is the paper's
        /// independent draws.
        #[arg(long, default_value_t = 1)]
        train_group: usize,
        /// m, how far a group's starts lie from its first's, in x and in y.
        #[arg(long, default_value_t = 0.02)]
        train_group_spread: f64,
        /// Which drawn scoops the dataset keeps. `planned` (the paper's
        /// protocol, the default since 2026-12-25): only those the arm's
        /// planner accepts (the UIUC UR5e for train and test, the WAM for
        /// OWLAT, from <config>/platforms/), as a robot collects; a refused
        /// draw is drawn again, counted by cause in the manifest.
        /// `every-draw`: every drawn tool path runs through the physics,
        /// also those no arm here could plan (the protocol of the reports
        /// made before, e.g. reports/eval/results.md).
        #[arg(long, value_enum, default_value_t = Collection::Planned)]
        collection: Collection,
        /// The same as `--collection planned` (the commands of the
        /// planned-collection reports name it).
        #[arg(long, conflicts_with = "collection")]
        planned: bool,
    },
    /// How repeatable a simulated scoop is: the same action on fresh
    /// copies of each test terrain, and moved by growing distances
    /// (repeatability.md + .csv).
    Repeatability {
        #[arg(long, default_value = "config")]
        config: PathBuf,
        #[arg(long, default_value = "reports/repeatability")]
        out: PathBuf,
        /// Random actions per terrain.
        #[arg(long, default_value_t = 8)]
        anchors: usize,
        /// Fresh-copy repeats of each.
        #[arg(long, default_value_t = 6)]
        repeats: usize,
        /// m, comma-separated.
        #[arg(
            long,
            default_value = "0.01,0.02,0.03,0.05,0.1,0.2",
            value_delimiter = ','
        )]
        distances: Vec<f64>,
        /// The dataset seed whose test terrains are studied.
        #[arg(long, default_value_t = 0)]
        dataset_seed: u64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A checkpoint whose 0-shot predictions of the anchors say what
        /// the camera explains (explained.md); e.g. models/sl-seed0.
        #[arg(long)]
        explain_with: Option<PathBuf>,
    },
    /// Volume distributions per material and composition vs the paper's targets.
    Stats {
        #[arg(long, default_value = "data/sim")]
        data: PathBuf,
        /// Report folder (stats.md, stats.csv, swept_ground.csv, volume_histogram.png).
        #[arg(long, default_value = "reports/dataset")]
        out: PathBuf,
        /// Folder with the simulator's assets: the drag's length and the
        /// scoop's mouth bound the ground a scoop sweeps.
        #[arg(long, default_value = "config")]
        config_dir: PathBuf,
    },
    /// A dataset of the episodes recorded in bags (a simulated or a real
    /// arm's sessions): each episode a terrain, each measured scoop a row
    /// with its patch cropped from its observation's tray map.
    FromBag {
        /// Bag folders (or .mcap / .db3 files) recorded with `scoop bag record`.
        #[arg(long = "bag", required = true)]
        bags: Vec<PathBuf>,
        /// Output folder (manifest.json + <split>.safetensors).
        #[arg(long)]
        out: PathBuf,
        /// The split the sessions become (test: evaluate on them; train).
        #[arg(long, default_value = "test")]
        split: String,
        /// How the recorded trays were filled (the bag cannot say).
        #[arg(long, value_enum, default_value_t = CompositionArg::Single)]
        composition: CompositionArg,
        /// Comma-separated material names of the recorded trays.
        #[arg(long, value_delimiter = ',')]
        materials: Vec<String>,
        /// Folder with perception.yaml (patch geometry) and materials.yaml.
        #[arg(long, default_value = "config")]
        config: PathBuf,
    },
}

/// `scoop dataset generate --collection`.
#[derive(Clone, Copy, PartialEq, Eq, Debug, ValueEnum)]
enum Collection {
    /// Only scoops the platform's planner accepts (the paper's protocol).
    Planned,
    /// Every drawn scoop through the physics.
    EveryDraw,
}

#[derive(Clone, Copy, ValueEnum)]
enum CompositionArg {
    Single,
    Mixture,
    Partition,
    Layers,
}

#[derive(Subcommand)]
enum SimCommand {
    /// PNGs of colour and depth for sample terrains of every composition,
    /// before and after a few scoops.
    Gallery {
        #[arg(long, default_value = "reports/gallery")]
        out: PathBuf,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "config")]
        config: PathBuf,
    },
    /// Starts the running simulator node (scoop_sim_node) over on another
    /// terrain: a dataset terrain by split and name, or a recipe with
    /// materials and a seed (the /sim/reset_terrain service).
    Reset {
        /// train, test or owlat (with --name); empty for a recipe.
        #[arg(long, default_value = "")]
        split: String,
        #[arg(long, default_value = "")]
        name: String,
        #[arg(long, default_value_t = 0)]
        dataset_seed: u64,
        /// config/terrains/<recipe>.yaml (without --split).
        #[arg(long, default_value = "")]
        recipe: String,
        #[arg(long, value_delimiter = ',')]
        materials: Vec<String>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The adaptive loop in one process: where each attempt's decision
    /// time goes (capture, predict, plan); writes a Markdown report.
    Loop {
        #[command(flatten)]
        config: ConfigArgs,
        #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
        platform: PathBuf,
        #[arg(long, default_value = "checkpoints/kcmd-seed0")]
        checkpoint: PathBuf,
        #[arg(long, default_value = "reports/bench_loop.md")]
        out: PathBuf,
        /// Attempts per terrain (B out of reach).
        #[arg(long, default_value_t = 6)]
        attempts: u32,
        /// Only the first N of the benchmark's five terrains.
        #[arg(long, default_value_t = 5)]
        terrains: usize,
        #[command(flatten)]
        view: view::ViewArgs,
    },
    /// Physics scoops/s, rendered frames/s, patch cropping, full dataset time.
    Sim {
        #[arg(long, default_value = "reports/bench_sim.md")]
        out: PathBuf,
        #[arg(long, default_value = "config")]
        config: PathBuf,
        /// Skip generating the full dataset (the slow part).
        #[arg(long)]
        quick: bool,
    },
    /// Controller timings per platform: goal planning and control steps over
    /// whole scoops against the mock arm.
    Controller {
        #[command(flatten)]
        config: ConfigArgs,
        /// Platform files, comma separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "config/platforms/uiuc_ur5e.yaml,config/platforms/owlat_wam.yaml"
        )]
        platforms: Vec<PathBuf>,
        /// Scoops per platform.
        #[arg(long, default_value_t = 20)]
        scoops: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "reports/bench_controller.md")]
        out: PathBuf,
    },
    /// The simulator node's work per control step and camera frame, and
    /// the real-time factor it allows, over whole scoops in process.
    SimNode {
        #[command(flatten)]
        config: ConfigArgs,
        /// The node's parameter file (terrain, camera rate, arm and contact).
        #[arg(long, default_value = "config/sim_node.yaml")]
        sim_params: PathBuf,
        #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
        platform: PathBuf,
        #[arg(long, default_value_t = 10)]
        scoops: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "reports/bench_sim_node.md")]
        out: PathBuf,
    },
    /// Prediction latency over the 11,520-action grid; full kCMD training time.
    Model {
        #[arg(long, default_value = "data/sim")]
        data: PathBuf,
        /// Checkpoint to time predictions with.
        #[arg(long, default_value = "models/kcmd-seed0")]
        model: PathBuf,
        #[arg(long, default_value = "config/model.yaml")]
        config: PathBuf,
        #[arg(long, default_value = "cpu")]
        device: String,
        #[arg(long, default_value = "reports/bench_model.md")]
        out: PathBuf,
        /// Skip the full kCMD training (the slow part).
        #[arg(long)]
        quick: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum QosChoice {
    /// rclpy default: reliable, keep last 10.
    Default,
    /// rclpy sensor data: best effort, keep last 5.
    Sensor,
    /// Latched: reliable, transient local, keep last 1.
    Latched,
}

#[derive(clap::Args, Debug)]
pub(crate) struct ConfigArgs {
    /// ROS 2 parameter file with the `scoop` section.
    #[arg(long, default_value = "config/scoop.yaml")]
    params: PathBuf,
    /// Node whose parameters to read (fully qualified name).
    #[arg(long, default_value = "/scoop/cli")]
    node: String,
}

impl ConfigArgs {
    pub(crate) fn load(&self) -> Result<(ScoopConfig, ActionGrid)> {
        let params = ParamFile::load(&self.params)?;
        let config: ScoopConfig = params.get(&self.node, "scoop")?;
        let grid = ActionGrid::new(&config.action_grid, &config.stiffness)?;
        Ok((config, grid))
    }
}

fn main() {
    let capped = scoop_model::cpu::cap_instruction_sets();
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or(scoop_ros::DEFAULT_LOG_FILTER),
    )
    .init();
    log::debug!("CPU kernels capped for reproducible training: {capped:?}");
    scoop_ros::process::keep_freed_heap();
    if let Err(e) = run(Cli::parse()) {
        // `scoop grid | head` closing the pipe early is not a failure.
        let broken_pipe = e.chain().any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        });
        if broken_pipe {
            return;
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Config(args) => {
            let (config, grid) = args.load()?;
            print_summary(&args, &config, &grid);
            Ok(())
        }
        Command::Grid { config, csv } => {
            let (_, grid) = config.load()?;
            write_grid_csv(&grid, &csv)
        }
        Command::Bag(command) => bag::run(command),
        Command::Interfaces => {
            echo::known_types().iter().for_each(|t| println!("{t}"));
            Ok(())
        }
        Command::Echo { topic, type_name, count, qos: q, full, timeout } => runtime()?.block_on(async move {
            let env = RosEnvironment::from_env()?;
            let mut node = SuiteNode::new(&env, "/scoop", &format!("echo_{}", std::process::id()))?;
            let profile = match q {
                QosChoice::Default => qos::default_qos(),
                QosChoice::Sensor => qos::sensor_data_qos(),
                QosChoice::Latched => qos::latched_qos(),
            };
            let shutdown = ShutdownSignal::from_os_signals()?;
            let mut print = |line: String| println!("{line}");
            let echoing = echo::echo(&mut node, &topic, &type_name, profile, count, full, &mut print);
            let limit = timeout.map(Duration::from_secs_f64).unwrap_or(Duration::MAX);
            let outcome = tokio::select! {
                r = echoing => r.map(|_| ()).map_err(anyhow::Error::from),
                _ = shutdown.requested() => Ok(()),
                _ = tokio::time::sleep(limit) => Err(anyhow::anyhow!("no (more) messages on {topic} within {limit:?}")),
            };
            node.shutdown().await;
            outcome
        }),
        Command::Dataset(DatasetCommand::Generate { out, seed, splits, scoops, config, fresh_train_terrain, train_group, train_group_spread, collection, planned }) => {
            let splits = splits
                .iter()
                .map(|s| scoop_dataset::Split::parse(s).ok_or_else(|| anyhow::anyhow!("unknown split {s:?} (train, test, owlat)")))
                .collect::<Result<Vec<_>>>()?;
            let assets = scoop_dataset::SimAssets::load(&config).with_context(|| format!("loading {}", config.display()))?;
            let start = std::time::Instant::now();
            let train_sampling = if train_group == 1 {
                scoop_dataset::ScoopSampling::INDEPENDENT
            } else {
                scoop_dataset::ScoopSampling::grouped(train_group, train_group_spread)?
            };
            let planned_by = if planned || collection == Collection::Planned {
                Some(scoop_dataset::SplitPlatforms::new(&config, std::path::Path::new("."))?)
            } else {
                None
            };
            let options = scoop_dataset::GenerateOptions { out: out.clone(), seed, splits, scoops_per_terrain: scoops, fresh_train_terrain, train_sampling, planned_by, progress: true };
            let manifest = scoop_dataset::generate(&assets, &options)?;
            let n: usize = manifest.splits.values().map(|s| s.scoops).sum();
            log::info!("wrote {n} scoops to {} in {:.1} s", out.display(), start.elapsed().as_secs_f64());
            Ok(())
        }
        Command::Dataset(DatasetCommand::Repeatability { config, out, anchors, repeats, distances, dataset_seed, seed, explain_with }) => {
            use scoop_dataset::repeatability as rep;
            let assets = scoop_dataset::SimAssets::load(&config).with_context(|| format!("loading {}", config.display()))?;
            let options = rep::RepeatabilityOptions { anchors, repeats, distances_m: distances, dataset_seed, seed };
            let progress = indicatif::ProgressBar::new(0).with_message("terrains");
            let results = rep::study(&assets, &options, &progress)?;
            progress.finish_and_clear();
            let md = rep::write_reports(&results, &options, &out)?;
            println!("{md}");
            if let Some(dir) = explain_with {
                let (model, card) = scoop_model::checkpoint::load(&dir, None, tch::Device::Cpu)
                    .with_context(|| format!("checkpoint {}", dir.display()))?;
                let rows = scoop_eval::explained::explain(&results, model.as_ref(), (card.patch.rows as usize, card.patch.cols as usize))?;
                let md = scoop_eval::explained::markdown(&rows, &format!("{} ({})", card.method, dir.display()));
                write_file(&out.join("explained.md"), &md)?;
                println!("{md}");
            }
            Ok(())
        }
        Command::Dataset(DatasetCommand::FromBag { bags, out, split, composition, materials, config }) => {
            use scoop_sim::recipe::Composition;
            let assets = scoop_dataset::SimAssets::load(&config).with_context(|| format!("loading {}", config.display()))?;
            let composition = match composition {
                CompositionArg::Single => Composition::Single,
                CompositionArg::Mixture => Composition::Mixture,
                CompositionArg::Partition => Composition::Partition,
                CompositionArg::Layers => Composition::Layers,
            };
            let options = scoop_dataset::sessions::SessionOptions { split: split.clone(), composition, materials };
            let (manifest, terrains) = scoop_dataset::sessions::dataset_from_bags(&bags, &out, &assets, &options)?;
            for t in &terrains {
                println!("{}: {} scoops ({} results left out: not executed or not measured)", t.episode_id, t.data.scoops.len(), t.left_out);
            }
            let n = manifest.splits.get(&split).map_or(0, |s| s.scoops);
            println!("wrote {n} scoops of {} episodes as split {split} to {}", terrains.len(), out.display());
            Ok(())
        }
        Command::Dataset(DatasetCommand::Stats { data, out, config_dir }) => {
            let dataset = scoop_dataset::Dataset::open(&data)?;
            let assets = scoop_dataset::SimAssets::load(&config_dir)
                .with_context(|| format!("loading the simulator's assets from {}", config_dir.display()))?;
            let swept = scoop_dataset::swept_ground::SweptGround::of(&assets);
            let report = scoop_dataset::stats::report(&dataset, &swept, &out)?;
            println!("{report}");
            Ok(())
        }
        Command::Sim(SimCommand::Reset { split, name, dataset_seed, recipe, materials, seed, timeout }) => {
            let request = scoop_msgs::srv::ResetTerrainRequest { split, name, dataset_seed, recipe, materials, seed };
            arm::reset_terrain(request, timeout)
        }
        Command::Sim(SimCommand::Gallery { out, seed, config }) => {
            let assets = scoop_dataset::SimAssets::load(&config)?;
            let files = scoop_dataset::gallery::write_gallery(&assets, &out, seed)?;
            log::info!("wrote {} images to {}", files.len(), out.display());
            Ok(())
        }
        Command::Bench(BenchCommand::Sim { out, config, quick }) => {
            let assets = scoop_dataset::SimAssets::load(&config)?;
            let report = scoop_dataset::bench::run(&assets, quick)?;
            write_file(&out, &report)?;
            println!("{report}");
            Ok(())
        }
        Command::Reachability { config, platform, out } => {
            let (scoop, grid) = config.load()?;
            let platform = scoop_controller::Platform::load(&platform, std::path::Path::new("."))?;
            let ik = scoop_controller::IkParams::for_feasibility();
            let report = scoop_controller::reachability::grid_reachability(&platform, &grid, &scoop.trajectory, &ik);
            let md = report.markdown(&grid);
            let out = out.unwrap_or_else(|| PathBuf::from(format!("reports/reachability_{}.md", platform.config.name)));
            write_file(&out, &md)?;
            println!("{md}");
            Ok(())
        }
        Command::Execute(args) => arm::execute(args),
        Command::Episode(args) => episode::episode(args),
        Command::View(args) => view::bridge(args),
        Command::Volume(VolumeCommand::Calibrate(args)) => episode::calibrate(args),
        Command::Train(args) => learn::train(args),
        Command::Eval(command) => learn::eval(command),
        Command::Distances { data, config, out } => learn::distances(&data, &config, &out),
        Command::Bench(BenchCommand::Controller { config, platforms, scoops, seed, out }) => {
            let (scoop, grid) = config.load()?;
            let mut timings = Vec::new();
            for path in &platforms {
                let platform = scoop_controller::Platform::load(path, std::path::Path::new("."))
                    .with_context(|| format!("loading platform {}", path.display()))?;
                log::info!("timing {} scoops on {}", scoops, platform.config.name);
                timings.push(scoop_controller::bench::time_controller(&platform, &grid, &scoop.trajectory, scoops, seed));
            }
            let md = scoop_controller::bench::markdown(&timings);
            write_file(&out, &md)?;
            println!("{md}");
            Ok(())
        }
        Command::Bench(BenchCommand::SimNode { config, sim_params, platform, scoops, seed, out }) => {
            let (scoop, grid) = config.load()?;
            let params = scoop_sim_node::SimNodeParams::load(&sim_params, "/sim/simulator")
                .with_context(|| format!("parameters of /sim/simulator in {}", sim_params.display()))?;
            let platform = scoop_controller::Platform::load(&platform, std::path::Path::new("."))
                .with_context(|| format!("loading platform {}", platform.display()))?;
            let assets = scoop_dataset::SimAssets::load(std::path::Path::new("config"))?;
            let mut world = scoop_sim_node::SimWorld::new(assets, &params.terrain.choice()?)?;
            log::info!("timing {scoops} scoops of the simulator node on {}", world.terrain_name());
            let timings = scoop_sim_node::bench::time_sim_node(&mut world, &platform, &params, &grid, &scoop.trajectory, scoops, seed);
            let md = scoop_sim_node::bench::markdown(&timings);
            write_file(&out, &md)?;
            println!("{md}");
            Ok(())
        }
        Command::Bench(BenchCommand::Loop { config, platform, checkpoint, out, attempts, terrains, view }) => {
            let (scoop, grid) = config.load()?;
            let platform = std::sync::Arc::new(scoop_controller::Platform::load(&platform, std::path::Path::new("."))?);
            let sim = scoop_eval::rollout::SimLoop::load_sim_params(std::path::Path::new("config/sim_node.yaml"))?;
            let loop_config = scoop_eval::rollout::LoopConfig::load(std::path::Path::new("config/loop.yaml"))?;
            let all = [("sand", 1), ("sand", 2), ("gravel", 4), ("pebbles", 7), ("mulch", 8)];
            anyhow::ensure!((1..=all.len()).contains(&terrains), "--terrains {terrains}: must be within [1, {}]", all.len());
            anyhow::ensure!(attempts >= 1, "--attempts {attempts}: must be at least 1");
            let view = view.start(platform.config.tray.size)?;
            let report = scoop_eval::rollout::bench(
                std::path::Path::new("config"),
                &checkpoint,
                platform,
                &grid,
                &scoop.trajectory,
                &sim,
                &loop_config,
                &all[..terrains],
                attempts,
                view.clone(),
            )?;
            view::finish(view);
            write_file(&out, &report)?;
            println!("{report}");
            Ok(())
        }
        Command::Bench(BenchCommand::Model { data, model, config, device, out, quick }) => {
            let config = scoop_model::ModelFile::load(&config)?;
            let device = scoop_eval::training::parse_device(&device)?;
            let report = scoop_eval::bench::run(&data, &model, &config, device, !quick)?;
            write_file(&out, &report)?;
            println!("{report}");
            Ok(())
        }
        Command::PublishGrid { config, seconds } => {
            let (_, grid) = config.load()?;
            runtime()?.block_on(publish_grid(grid, seconds))
        }
    }
}

/// Writes a report or table, creating its folder.
pub(crate) fn write_file(path: &std::path::Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

pub(crate) fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")
}

fn print_summary(args: &ConfigArgs, config: &ScoopConfig, grid: &ActionGrid) {
    let axis = |name: &str, v: &[f64], unit: &str, scale: f64| {
        let first = v.first().copied().unwrap_or(f64::NAN) * scale;
        let last = v.last().copied().unwrap_or(f64::NAN) * scale;
        println!(
            "  {name:<10} {:>3} values  {first:.3} .. {last:.3} {unit}",
            v.len()
        );
    };
    println!("{} ({}): valid", args.params.display(), args.node);
    println!(
        "action grid in frame '{}': {} actions, {} patches",
        grid.frame_id,
        grid.len(),
        grid.patch_count()
    );
    axis("x", &grid.x, "m", 1.0);
    axis("y", &grid.y, "m", 1.0);
    axis("yaw", &grid.yaw, "deg", 180.0 / std::f64::consts::PI);
    axis("depth", &grid.depth, "m", 1.0);
    for level in &config.stiffness.levels {
        println!(
            "  stiffness  {:<5} {} N/m, {} N m/rad",
            level.name.name(),
            level.gains.linear,
            level.gains.torsional
        );
    }
    let t = &config.trajectory;
    println!(
        "trajectory: attack {} deg, drag {} m, close {} deg, lift {} m",
        t.attack_angle_deg, t.drag_length, t.close_angle_deg, t.lift_height
    );
}

fn write_grid_csv(grid: &ActionGrid, path: &str) -> Result<()> {
    use std::io::Write;
    let mut out: Box<dyn Write> = if path == "-" {
        Box::new(std::io::stdout().lock())
    } else {
        Box::new(std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {path}"))?,
        ))
    };
    writeln!(
        out,
        "index,x,y,yaw,depth,stiffness,linear_stiffness,torsional_stiffness"
    )?;
    for a in grid.actions() {
        writeln!(
            out,
            "{},{},{},{},{},{},{},{}",
            a.grid_index.unwrap_or_default(),
            a.x,
            a.y,
            a.yaw,
            a.depth,
            a.stiffness.name(),
            a.gains.linear,
            a.gains.torsional
        )?;
    }
    out.flush()?;
    Ok(())
}

async fn publish_grid(grid: ActionGrid, seconds: Option<f64>) -> Result<()> {
    let env = RosEnvironment::from_env()?;
    let mut node = SuiteNode::new(&env, "/scoop", "action_grid_publisher")?;
    let publisher =
        node.publisher::<scoop_msgs::msg::ActionGrid>(topics::ACTION_GRID, qos::latched_qos())?;
    let message = convert::grid_to_msg(&grid);
    let shutdown = ShutdownSignal::from_os_signals()?;
    let stop = seconds
        .map(Duration::from_secs_f64)
        .unwrap_or(Duration::MAX);
    log::info!(
        "publishing the {}-action grid on {}",
        grid.len(),
        topics::ACTION_GRID
    );
    let publishing = async {
        // Latched, and republished so late joiners with volatile QoS see it too.
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        loop {
            tick.tick().await;
            if let Err(e) = publisher.async_publish(message.clone()).await {
                log::warn!("publishing the action grid failed: {e:?}");
            }
        }
    };
    tokio::select! {
        _ = publishing => {}
        _ = shutdown.requested() => {}
        _ = tokio::time::sleep(stop) => {}
    }
    drop(publisher);
    node.shutdown().await;
    Ok(())
}
