//! Running the experiments over checkpoints (methods x seeds), training
//! the missing ones first when asked.

use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};
use scoop_dataset::Split;
use scoop_model::checkpoint;
use scoop_model::{Method, ModelFile};
use serde::Serialize;
use tch::Device;

use crate::experiments::{
    deploy, prediction_scores, test_terrains, Acquisition, RankingStep, StoppedGroundReplay,
};
use crate::load::load_split;
use crate::training::{checkpoint_dir, load_checkpoint, train_on_split, TrainRequest};
use crate::EvalError;

pub struct SuiteOptions {
    /// The dataset checkpoints train on; its test split is evaluated unless
    /// `test_data` names another dataset.
    pub data: PathBuf,
    /// Evaluate on this dataset's test split instead (a user's own
    /// terrains); checkpoints are used as they are.
    pub test_data: Option<PathBuf>,
    pub models: PathBuf,
    pub config: ModelFile,
    pub methods: Vec<Method>,
    pub seeds: Vec<u64>,
    pub device: Device,
    /// Train checkpoints that are missing (SL first; kCMD variants reuse it).
    pub train_missing: bool,
    pub deployment: bool,
    pub accuracy: bool,
    pub acquisition: Acquisition,
    /// The loop's stopped-ground rule replayed in the deployment (None:
    /// the paper's protocol, every untried scoop a candidate).
    pub stopped_ground: Option<StoppedGroundReplay>,
    pub shots: Vec<usize>,
    pub query_size: usize,
    /// Random query/support draws per terrain and model.
    pub draws: usize,
    pub progress: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct DeploymentRow {
    pub method: Method,
    pub seed: u64,
    pub terrain: String,
    pub attempts: usize,
    pub threshold_cm3: f32,
}

/// One attempt's ranking in one deployment (see `RankingStep`).
#[derive(Debug, Clone, Serialize)]
pub struct RankingRow {
    pub method: Method,
    pub seed: u64,
    pub terrain: String,
    pub step: RankingStep,
}

#[derive(Debug, Clone, Serialize)]
pub struct AccuracyRow {
    pub method: Method,
    pub seed: u64,
    pub terrain: String,
    pub shots: usize,
    pub mae_cm3: f64,
    /// Gaussian predictive NLL (nats per scoop) and the shares within 1 and
    /// 2 sd; empty for point-estimate models (SL, iMAML).
    pub nll: Option<f64>,
    pub within_1sd: Option<f64>,
    pub within_2sd: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReferenceRow {
    pub terrain: String,
    pub threshold_cm3: f32,
    pub successes: usize,
    pub random_policy_attempts: f64,
}

#[derive(Debug, Default, Serialize)]
pub struct SuiteResults {
    /// The dataset whose test split was evaluated.
    pub test_data: PathBuf,
    /// Scoops per test terrain (the candidates deployment chooses among).
    pub scoops_per_terrain: usize,
    /// Query scoops per accuracy draw.
    pub query_size: usize,
    pub deployment: Vec<DeploymentRow>,
    pub ranking: Vec<RankingRow>,
    pub accuracy: Vec<AccuracyRow>,
    pub reference: Vec<ReferenceRow>,
    pub train_seconds: Vec<(Method, u64, f64)>,
    pub acquisition: Acquisition,
    pub stopped_ground: Option<StoppedGroundReplay>,
    pub shots: Vec<usize>,
    pub draws: usize,
    pub seeds: Vec<u64>,
}

pub(crate) fn bar(progress: bool, len: u64) -> ProgressBar {
    if !progress {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    if let Ok(style) =
        ProgressStyle::with_template("{bar:30} {pos}/{len} [{elapsed_precise}] {msg}")
    {
        pb.set_style(style);
    }
    pb
}

/// Trains every missing (method, seed) checkpoint under `models`.
pub fn ensure_checkpoints(o: &SuiteOptions) -> Result<(), EvalError> {
    let mut todo: Vec<(Method, u64)> = Vec::new();
    let needs_sl = o.methods.iter().any(|m| m.is_kcmd());
    for &seed in &o.seeds {
        let mut methods = o.methods.clone();
        if needs_sl && !methods.contains(&Method::Sl) {
            methods.push(Method::Sl);
        }
        methods.sort_by_key(|m| *m != Method::Sl);
        for m in methods {
            if !checkpoint_dir(&o.models, m, seed)
                .join(checkpoint::CARD_FILE)
                .exists()
            {
                todo.push((m, seed));
            }
        }
    }
    if todo.is_empty() {
        return Ok(());
    }
    let split = load_split(&o.data, Split::Train, &o.config.model)?;
    let distances = if todo
        .iter()
        .any(|(m, _)| m.kcmd_split() == Some(scoop_model::train::SplitRule::OptimalTransport))
    {
        Some(scoop_model::train::kcmd_task_distances(
            &split.samples,
            o.config.model.depth_scale,
            &Default::default(),
        )?)
    } else {
        None
    };
    let pb = bar(o.progress, todo.len() as u64);
    for (method, seed) in todo {
        pb.set_message(format!("training {method} seed {seed}"));
        let sl_dir = checkpoint_dir(&o.models, Method::Sl, seed);
        let reuse_sl = method.is_kcmd() && sl_dir.join(checkpoint::CARD_FILE).exists();
        let req = TrainRequest {
            method,
            data: o.data.clone(),
            out: checkpoint_dir(&o.models, method, seed),
            config: o.config.clone(),
            seed,
            device: o.device,
            pretrained_sl: reuse_sl.then_some(sl_dir),
            distances: distances.clone(),
            progress: ProgressBar::hidden(),
        };
        let card = train_on_split(&req, &split)?;
        log::info!(
            "trained {method} seed {seed} in {:.1} s",
            card.train_seconds
        );
        pb.inc(1);
    }
    pb.finish_and_clear();
    Ok(())
}

pub fn run(o: &SuiteOptions) -> Result<SuiteResults, EvalError> {
    if o.train_missing {
        ensure_checkpoints(o)?;
    }
    let test_data = o.test_data.clone().unwrap_or_else(|| o.data.clone());
    let test = load_split(&test_data, Split::Test, &o.config.model)?;
    let terrains = test_terrains(&test, o.device)?;
    let mut results = SuiteResults {
        scoops_per_terrain: terrains
            .iter()
            .map(|t| t.volume_cm3.len())
            .max()
            .unwrap_or(0),
        query_size: o.query_size,
        test_data,
        acquisition: o.acquisition,
        stopped_ground: o.stopped_ground,
        shots: o.shots.clone(),
        draws: o.draws,
        seeds: o.seeds.clone(),
        ..Default::default()
    };
    for t in terrains.iter().filter(|t| t.scoopable) {
        results.reference.push(ReferenceRow {
            terrain: t.name.clone(),
            threshold_cm3: t.threshold_cm3,
            successes: t.successes,
            random_policy_attempts: crate::experiments::random_policy_attempts(t),
        });
    }
    let pb = bar(o.progress, (o.methods.len() * o.seeds.len()) as u64);
    for &method in &o.methods {
        for &seed in &o.seeds {
            pb.set_message(format!("{method} seed {seed}"));
            let (model, card) =
                load_checkpoint(&o.models, method, seed, &o.config.model, o.device)?;
            results
                .train_seconds
                .push((method, seed, card.train_seconds));
            if o.deployment {
                for t in terrains.iter().filter(|t| t.scoopable) {
                    let trace = deploy(model.as_ref(), t, o.acquisition, o.stopped_ground)?;
                    results
                        .ranking
                        .extend(trace.ranking.iter().map(|&step| RankingRow {
                            method,
                            seed,
                            terrain: t.name.clone(),
                            step,
                        }));
                    results.deployment.push(DeploymentRow {
                        method,
                        seed,
                        terrain: t.name.clone(),
                        attempts: trace.attempts,
                        threshold_cm3: t.threshold_cm3,
                    });
                }
            }
            if o.accuracy {
                for (ti, t) in terrains.iter().enumerate() {
                    // The same draws for every model: seeded by terrain and model seed.
                    let scores = prediction_scores(
                        model.as_ref(),
                        t,
                        &o.shots,
                        o.query_size,
                        o.draws,
                        1000 * seed + ti as u64,
                    )?;
                    for (&shots, score) in o.shots.iter().zip(scores) {
                        results.accuracy.push(AccuracyRow {
                            method,
                            seed,
                            terrain: t.name.clone(),
                            shots,
                            mae_cm3: score.mae_cm3,
                            nll: score.nll,
                            within_1sd: score.within_1sd,
                            within_2sd: score.within_2sd,
                        });
                    }
                }
            }
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    Ok(results)
}
