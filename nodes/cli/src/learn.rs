//! `scoop train` and `scoop eval ...`: argument parsing around scoop_eval.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use scoop_eval::training::{parse_device, train_to_checkpoint, TrainRequest};
use scoop_model::{Method, ModelFile};
use scoop_planner::Policy;

fn parse_method(s: &str) -> Result<Method, String> {
    Method::parse(s).ok_or_else(|| {
        format!(
            "unknown method `{s}` (one of {})",
            Method::ALL.map(|m| m.name()).join(", ")
        )
    })
}

#[derive(Args)]
pub struct TrainArgs {
    /// sl, kcmd, dkmt, cnp, imaml, kcmd-random or kcmd-manual.
    #[arg(long, value_parser = parse_method)]
    method: Method,
    /// Dataset folder (its train split is used).
    #[arg(long, default_value = "data/sim")]
    data: PathBuf,
    /// Checkpoint folder to write (weights.safetensors + model.json).
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value = "config/model.yaml")]
    config: PathBuf,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// kCMD variants: reuse this SL checkpoint (same seed, same data) as
    /// theta_f, theta_m instead of training them again (the same theta_f,
    /// theta_m; the folds then draw other splits from the seed's stream).
    /// `scoop eval --train-missing` trains kCMD this way, so the reports'
    /// checkpoints are reproduced with it; the card records the SL used.
    #[arg(long)]
    pretrained_sl: Option<PathBuf>,
}

pub fn spinner() -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    if let Ok(style) = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}") {
        pb.set_style(style);
    }
    pb.enable_steady_tick(std::time::Duration::from_millis(200));
    pb
}

pub fn train(args: TrainArgs) -> Result<()> {
    if args.method.is_kcmd() && args.pretrained_sl.is_none() {
        warn_of_a_reusable_sl(&args.out, args.seed);
    }
    let config = ModelFile::load(&args.config)?;
    let device = parse_device(&args.device)?;
    let progress = spinner();
    let req = TrainRequest {
        method: args.method,
        data: args.data,
        out: args.out.clone(),
        config,
        seed: args.seed,
        device,
        pretrained_sl: args.pretrained_sl,
        distances: None,
        progress: progress.clone(),
    };
    let card = train_to_checkpoint(&req).with_context(|| format!("training {}", args.method))?;
    progress.finish_and_clear();
    log::info!(
        "{} seed {}: trained in {:.1} s -> {}",
        card.method,
        card.seed,
        card.train_seconds,
        args.out.display()
    );
    for (k, v) in &card.metrics {
        println!("{k}: {v:.5}");
    }
    Ok(())
}

/// A kCMD trained alone is another model of its seed than the one the
/// experiments train on the seed's SL checkpoint: said where that
/// checkpoint lies beside `out`, since reproducing a report is the usual
/// reason to train into a models folder.
fn warn_of_a_reusable_sl(out: &std::path::Path, seed: u64) {
    let Some(models) = out.parent() else { return };
    let sl = scoop_eval::training::checkpoint_dir(models, Method::Sl, seed);
    if sl.join(scoop_model::checkpoint::CARD_FILE).exists() {
        log::warn!(
            "training kCMD's mean again: {} is beside it, which `scoop eval --train-missing` \
             reuses (--pretrained-sl {}); trained alone, the seed draws other folds",
            sl.display(),
            sl.display()
        );
    }
}

/// Where every `scoop eval` command finds its data and checkpoints and
/// writes its reports.
#[derive(Args)]
pub struct EvalPaths {
    /// The dataset the checkpoints train on (when trained here); its test
    /// split is evaluated.
    #[arg(long, default_value = "data/sim")]
    data: PathBuf,
    /// Evaluate trained checkpoints on the test split of another dataset
    /// (your own terrains: `scoop dataset generate --config DIR`), without
    /// retraining. Default: the test split of --data.
    #[arg(long)]
    test_data: Option<PathBuf>,
    /// Checkpoints, one folder per <method>-seed<seed>.
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// Report folder.
    #[arg(long, default_value = "reports/eval")]
    out: PathBuf,
}

#[derive(Args)]
pub struct EvalArgs {
    #[command(flatten)]
    paths: EvalPaths,
    #[arg(long, default_value = "config/model.yaml")]
    config: PathBuf,
    /// Methods (default: those of the experiment).
    #[arg(long, value_delimiter = ',', value_parser = parse_method)]
    methods: Vec<Method>,
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    seeds: Vec<u64>,
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Train checkpoints that are missing instead of failing.
    #[arg(long)]
    train_missing: bool,
    /// UCB exploration weight of the adaptive methods.
    #[arg(long, default_value_t = 2.0)]
    gamma: f64,
    /// How the adaptive methods choose: ucb (the paper's) or reach (the
    /// chance of reaching B under the predictive; beyond the paper).
    #[arg(long, default_value = "ucb", value_parser = parse_adaptive_policy)]
    policy: Policy,
    #[arg(long, value_delimiter = ',', default_value = "0,5,10")]
    shots: Vec<usize>,
    /// Random query/support draws per terrain and model (accuracy).
    #[arg(long, default_value_t = 10)]
    draws: usize,
    /// Deployment: after a recorded jam, avoid the untried scoops that
    /// would meet its ground again (the closed loop's stopped-ground rule,
    /// beyond the paper) or keep them (the paper's protocol).
    #[arg(long, default_value = "keep", value_parser = parse_stopped_ground, action = clap::ArgAction::Set)]
    stopped_ground: bool,
    /// Where the rule's loop.yaml and the drag's scoop.yaml are.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
}

#[derive(Subcommand)]
pub enum EvalCommand {
    /// Simulated deployment: attempts until reward >= B per test terrain.
    Deployment(EvalArgs),
    /// k-shot prediction accuracy (MAE at 0, 5, 10 shots).
    Accuracy(EvalArgs),
    /// kCMD's splits: OT vs Random vs Manual, both experiments.
    Ablation(EvalArgs),
    /// Every method, both experiments and the ablation; trains what is missing.
    All(EvalArgs),
    /// Closed-loop rollouts in simulation: the adaptive loop per method on
    /// every scoopable test terrain, the terrain evolving (the paper's
    /// physical trials).
    Rollouts(RolloutArgs),
    /// OWLAT zero-shot transfer: the WAM on OWLAT terrains, a fixed number
    /// of attempts each, compared by volume per attempt (the paper's
    /// panel D).
    Owlat(OwlatArgs),
    /// Bootstrap intervals and paired differences from a report's CSV
    /// (deployment.csv, rollouts.csv): terrains and seeds resampled.
    Intervals(IntervalArgs),
    /// Do a terrain's scoops say the right thing about each other? The
    /// models' implied correlations between pairs of recorded scoops
    /// against their residuals' actual correlations, by distance apart.
    Residuals(ResidualArgs),
    /// The dataset's physics against the loop's: recorded scoops run
    /// again on fresh copies of their terrains through the executor the
    /// dataset records with and through the controller driving the
    /// simulated arm; jam rates, volumes and forces side by side.
    ExecutionGap(ExecutionGapArgs),
}

#[derive(Args)]
pub struct ExecutionGapArgs {
    #[arg(long, default_value = "data/sim")]
    data: PathBuf,
    /// train, test or owlat (test: each scoop met the initial terrain).
    #[arg(long, default_value = "test", value_parser = parse_split)]
    split: scoop_dataset::Split,
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Recorded scoops drawn per terrain.
    #[arg(long, default_value_t = 30)]
    scoops: usize,
    /// Executor draws per scoop.
    #[arg(long, default_value_t = 3)]
    executor_draws: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Report folder (execution_gap.md, execution_gap.csv).
    #[arg(long, default_value = "reports/eval/execution_gap")]
    out: PathBuf,
}

fn execution_gap(args: ExecutionGapArgs) -> Result<()> {
    let options = scoop_eval::execution_gap::GapOptions {
        data: args.data,
        split: args.split,
        config_dir: args.config_dir,
        platform: args.platform,
        scoops_per_terrain: args.scoops,
        executor_draws: args.executor_draws,
        seed: args.seed,
        progress: true,
    };
    let run = scoop_eval::execution_gap::run(&options)?;
    let md = scoop_eval::execution_gap::write_reports(&run, &options, &args.out)?;
    println!("{md}");
    log::info!("execution gap in {}", args.out.display());
    Ok(())
}

#[derive(Args)]
pub struct ResidualArgs {
    /// The dataset whose terrains are paired.
    #[arg(long, default_value = "data/sim")]
    data: PathBuf,
    /// train, test or owlat (the WAM's terrains: what the models carry
    /// there from the UIUC terrains).
    #[arg(long, default_value = "test", value_parser = parse_split)]
    split: scoop_dataset::Split,
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// Report folder (residuals.md, residuals.csv; scoops.csv with --scoops).
    #[arg(long, default_value = "reports/eval/residuals")]
    out: PathBuf,
    #[arg(long, default_value = "config/model.yaml")]
    config: PathBuf,
    /// Folder with the simulator's assets: each terrain is built again as
    /// the dataset's generator built it, for the material under a scoop.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    #[arg(long, value_delimiter = ',', value_parser = parse_method, default_value = "kcmd")]
    methods: Vec<Method>,
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    seeds: Vec<u64>,
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Also write scoops.csv: every studied scoop with its action, the
    /// material under it, its outcome and each checkpoint's 0-shot mean and
    /// sd (about 90 bytes a scoop and checkpoint), for analyses of your own.
    #[arg(long)]
    scoops: bool,
}

fn parse_split(s: &str) -> Result<scoop_dataset::Split, String> {
    scoop_dataset::Split::parse(s).ok_or_else(|| format!("--split {s:?}: train, test or owlat"))
}

fn residuals(args: ResidualArgs) -> Result<()> {
    let options = scoop_eval::residuals::StudyOptions {
        data: args.data,
        split: args.split,
        assets_dir: args.config_dir,
        models: args.models,
        config: ModelFile::load(&args.config)?.model,
        methods: args.methods,
        seeds: args.seeds,
        device: parse_device(&args.device)?,
        progress: true,
        keep_scoops: args.scoops,
    };
    let results = scoop_eval::residuals::study(&options)?;
    let md = scoop_eval::residuals::write_reports(&results, &options, &args.out)?;
    println!("{md}");
    log::info!("residual study in {}", args.out.display());
    Ok(())
}

#[derive(Args)]
pub struct IntervalArgs {
    /// A CSV with method, seed, terrain and attempts columns.
    #[arg(long)]
    csv: PathBuf,
    /// The method the others are compared with.
    #[arg(long, default_value = "kcmd")]
    reference: String,
    #[arg(long, default_value_t = scoop_eval::intervals::RESAMPLES)]
    resamples: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Count a row whose `success` is false as this many attempts
    /// (rollouts.csv: the budget).
    #[arg(long)]
    failure_attempts: Option<f64>,
    /// Also write the Markdown here.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn intervals(args: IntervalArgs) -> Result<()> {
    let trials = scoop_eval::intervals::read_trials(&args.csv, args.failure_attempts)?;
    let md = scoop_eval::intervals::intervals(&trials, &args.reference, args.resamples, args.seed)?
        .markdown();
    let md = format!(
        "From `{}` ({} trials).\n\n{md}",
        args.csv.display(),
        trials.len()
    );
    println!("{md}");
    if let Some(out) = &args.out {
        std::fs::write(out, &md).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

#[derive(Args)]
pub struct RolloutArgs {
    /// The test split gives the terrains and their B.
    #[command(flatten)]
    paths: EvalPaths,
    /// Folder with the simulator's assets and scoop, loop, sim_node and model YAML.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Methods and policies: any `scoop train --method` (sl, kcmd,
    /// kcmd-random, kcmd-manual, kcmd-offset, kcmd-adapt, kcmd-spatial,
    /// kcmd-place, kcmd-path, kcmd-look, kcmd-press, kcmd-jam, dkmt, cnp, imaml),
    /// volmax, random; default: the paper's nine.
    #[arg(long, value_delimiter = ',', value_parser = parse_contender)]
    methods: Vec<scoop_eval::rollouts::Contender>,
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    seeds: Vec<u64>,
    /// Attempts before an episode counts as a failure.
    #[arg(long, default_value_t = 20)]
    budget: u32,
    #[arg(long, default_value_t = 2.0)]
    gamma: f64,
    /// How the adaptive methods choose: ucb (the paper's) or reach.
    #[arg(long, default_value = "ucb", value_parser = parse_adaptive_policy)]
    policy: Policy,
    /// Only the first N scoopable test terrains.
    #[arg(long)]
    terrains: Option<usize>,
    /// Terrains whose kCMD and SL trials (first seed) are drawn attempt by
    /// attempt (the paper's figure of example trials); NAME* is the first
    /// scoopable terrain starting with NAME. "none" draws none.
    #[arg(long, value_delimiter = ',', default_value = "single_rock,layers_*")]
    figures: Vec<String>,
    /// Attempts drawn per figure (the first N; the paper's shows up to 6).
    #[arg(long, default_value_t = 6)]
    figure_attempts: usize,
    /// After a jam: `avoid` passes over scoops that sweep the same ground
    /// at least as deep, `keep` leaves them candidates. Default: config/loop.yaml's
    /// `planner.stopped_ground`.
    #[arg(long, value_parser = parse_stopped_ground)]
    stopped_ground: Option<bool>,
}

fn parse_stopped_ground(s: &str) -> Result<bool, String> {
    match s {
        "avoid" => Ok(true),
        "keep" => Ok(false),
        other => Err(format!("--stopped-ground {other:?}: avoid or keep")),
    }
}

#[derive(Args)]
pub struct OwlatArgs {
    /// Checkpoints (the models trained on the UIUC terrains).
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// Report folder (owlat.md, owlat.csv, owlat_attempts.csv, rollout_trials/).
    #[arg(long, default_value = "reports/eval")]
    out: PathBuf,
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    #[arg(long, default_value = "config/platforms/owlat_wam.yaml")]
    platform: PathBuf,
    /// config/terrains/<recipe>.yaml.
    #[arg(long, default_value = "owlat")]
    recipe: String,
    /// Terrain seeds: one terrain each.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2,3,4,5,6,7,8,9")]
    terrain_seeds: Vec<u64>,
    #[arg(long, value_delimiter = ',', value_parser = parse_contender, default_value = "kcmd,sl,volmax")]
    methods: Vec<scoop_eval::rollouts::Contender>,
    /// Model seeds.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    seeds: Vec<u64>,
    /// Attempts per episode (no B: every episode makes them all).
    #[arg(long, default_value_t = 5)]
    attempts: u32,
    #[arg(long, default_value_t = 2.0)]
    gamma: f64,
    /// After a jam: avoid or keep the ground that stopped the arm
    /// (default: config/loop.yaml's `planner.stopped_ground`).
    #[arg(long, value_parser = parse_stopped_ground)]
    stopped_ground: Option<bool>,
}

fn owlat(args: OwlatArgs) -> Result<()> {
    if args.attempts == 0 || args.terrain_seeds.is_empty() {
        anyhow::bail!("--attempts and --terrain-seeds: at least one of each");
    }
    let first = args.terrain_seeds[0];
    let options = scoop_eval::rollouts::RolloutOptions {
        // No dataset: the terrains come from the recipe.
        data: PathBuf::new(),
        models: args.models,
        config_dir: args.config_dir,
        platform: args.platform,
        contenders: args.methods.clone(),
        seeds: args.seeds,
        budget: args.attempts,
        // No B to reach: the paper's UCB.
        acquisition: scoop_eval::experiments::Acquisition {
            adaptive: Policy::Ucb,
            gamma: args.gamma,
        },
        terrains: scoop_eval::rollouts::TerrainSource::Recipe {
            recipe: args.recipe.clone(),
            seeds: args.terrain_seeds,
        },
        progress: true,
        // The paper's panel B of its OWLAT figure (kCMD's first three
        // attempts), and the same of the others beside it.
        figures: scoop_eval::rollouts::FigureTrials {
            contenders: args.methods.clone(),
            terrains: vec![format!("{}_seed{first}", args.recipe)],
            attempts: Some(3),
        },
        avoid_stopped_ground: args.stopped_ground,
    };
    let rollouts = scoop_eval::rollouts::run(&options)?;
    let md = scoop_eval::owlat::write_reports(&rollouts, options.budget, &args.out)?;
    println!("{}", md.split("\n## Episodes").next().unwrap_or(&md));
    log::info!("OWLAT report in {}", args.out.join("owlat.md").display());
    Ok(())
}

fn parse_adaptive_policy(s: &str) -> Result<Policy, String> {
    match Policy::parse(s) {
        Some(p @ (Policy::Ucb | Policy::Reach)) => Ok(p),
        _ => Err(format!("--policy {s:?}: ucb or reach")),
    }
}

fn parse_contender(s: &str) -> Result<scoop_eval::rollouts::Contender, String> {
    scoop_eval::rollouts::Contender::parse(s).ok_or_else(|| {
        let methods: Vec<&str> = scoop_model::Method::ALL.iter().map(|m| m.name()).collect();
        format!(
            "--methods {s:?}: one of {}, volmax, random",
            methods.join(", ")
        )
    })
}

fn rollouts(args: RolloutArgs) -> Result<()> {
    let options = scoop_eval::rollouts::RolloutOptions {
        data: args.paths.test_data.unwrap_or(args.paths.data),
        models: args.paths.models,
        config_dir: args.config_dir,
        platform: args.platform,
        contenders: if args.methods.is_empty() {
            scoop_eval::rollouts::Contender::PAPER.to_vec()
        } else {
            args.methods
        },
        seeds: args.seeds,
        budget: args.budget,
        acquisition: scoop_eval::experiments::Acquisition {
            adaptive: args.policy,
            gamma: args.gamma,
        },
        terrains: scoop_eval::rollouts::TerrainSource::TestSplit {
            limit: args.terrains,
        },
        progress: true,
        figures: scoop_eval::rollouts::FigureTrials {
            terrains: args.figures.into_iter().filter(|t| t != "none").collect(),
            attempts: Some(args.figure_attempts),
            ..scoop_eval::rollouts::FigureTrials::paper()
        },
        avoid_stopped_ground: args.stopped_ground,
    };
    if options.budget == 0 {
        anyhow::bail!("--budget 0: at least one attempt");
    }
    let rollouts = scoop_eval::rollouts::run(&options)?;
    let md = scoop_eval::rollouts::write_reports(&rollouts, options.budget, &args.paths.out)?;
    println!("{}", md.split("\n## Episodes").next().unwrap_or(&md));
    log::info!(
        "rollouts in {}",
        args.paths.out.join("rollouts.md").display()
    );
    Ok(())
}

pub fn eval(command: EvalCommand) -> Result<()> {
    let main_methods = vec![
        Method::Kcmd,
        Method::Sl,
        Method::Dkmt,
        Method::Cnp,
        Method::Imaml,
    ];
    let (args, deployment, accuracy, default_methods, force_train) = match command {
        EvalCommand::Deployment(a) => (a, true, false, main_methods, false),
        EvalCommand::Accuracy(a) => (a, false, true, main_methods, false),
        EvalCommand::Ablation(a) => (
            a,
            true,
            true,
            vec![Method::Kcmd, Method::KcmdRandom, Method::KcmdManual],
            false,
        ),
        EvalCommand::All(a) => (a, true, true, Method::ALL.to_vec(), true),
        EvalCommand::Rollouts(a) => return rollouts(a),
        EvalCommand::Owlat(a) => return owlat(a),
        EvalCommand::Intervals(a) => return intervals(a),
        EvalCommand::Residuals(a) => return residuals(a),
        EvalCommand::ExecutionGap(a) => return execution_gap(a),
    };
    let options = scoop_eval::suite::SuiteOptions {
        data: args.paths.data,
        test_data: args.paths.test_data,
        models: args.paths.models,
        config: ModelFile::load(&args.config)?,
        methods: if args.methods.is_empty() {
            default_methods
        } else {
            args.methods
        },
        seeds: args.seeds,
        device: parse_device(&args.device)?,
        train_missing: args.train_missing || force_train,
        deployment,
        accuracy,
        acquisition: scoop_eval::experiments::Acquisition {
            adaptive: args.policy,
            gamma: args.gamma,
        },
        stopped_ground: if args.stopped_ground {
            Some(scoop_eval::experiments::StoppedGroundReplay::load(
                &args.config_dir,
                true,
            )?)
        } else {
            None
        },
        shots: args.shots,
        query_size: 80,
        draws: args.draws,
        progress: true,
    };
    let results = scoop_eval::suite::run(&options)?;
    let summary = scoop_eval::report::write_reports(&results, &args.paths.out)?;
    println!("{summary}");
    log::info!("reports in {}", args.paths.out.display());
    Ok(())
}

/// Task-to-task Sinkhorn divergences of a split, as CSV.
pub fn distances(
    data: &std::path::Path,
    config: &std::path::Path,
    out: &std::path::Path,
) -> Result<()> {
    let config = ModelFile::load(config)?;
    let split = scoop_eval::load::load_split(data, scoop_dataset::Split::Train, &config.model)?;
    let start = std::time::Instant::now();
    let d = scoop_model::train::kcmd_task_distances(
        &split.samples,
        config.model.depth_scale,
        &Default::default(),
    )?;
    log::info!(
        "{} x {} task divergences in {:.1} s",
        d.len(),
        d.len(),
        start.elapsed().as_secs_f64()
    );
    let names: Vec<&str> = split
        .samples
        .tasks
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    let mut csv = format!("task,{}\n", names.join(","));
    for (name, row) in names.iter().zip(&d) {
        csv += &format!(
            "{name},{}\n",
            row.iter()
                .map(|v| format!("{v:.6}"))
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    crate::write_file(out, &csv)
}
