//! scoop_model_node: a trained volume model (kCMD or any baseline)
//! serving the episode.
//!
//! Each PatchBatch (/scoop/patches) is answered with ScoopPredictions for
//! every action of the grid, conditioned on the current episode's results
//! (/scoop/result). The episode is the one /scoop/episode_status names (a
//! new one starts with an empty support set). The support set is journaled
//! (synced before it is used) and the latest observations spooled beside
//! it; started again after a crash, the node resumes the episode from
//! them and the latched results, and predicts the next PatchBatch
//! published (the planner captures anew, asking for every patch, when
//! one goes unanswered). A batch may carry only the patches changed since
//! an earlier observation; the node rebuilds the rest from it. When a
//! result arrives after the next patches, that observation is predicted
//! again, so whichever of the two comes first, the planner gets
//! predictions that include the result.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use futures::StreamExt;
use scoop_core::config::load_yaml_section;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig, ScoopStatus};
use scoop_model::serving::{GridActions, GridPredictor, ModelNodeConfig, ServingError};
use scoop_model::{checkpoint, CheckpointError};
use scoop_msgs::msg::{EpisodeStatus, PatchBatch, ScoopPredictions, ScoopResult};
use scoop_msgs::std_msgs::Header;
use scoop_perception::observation::patches_from_batch;
use scoop_ros::names::{frames, topics};
use scoop_ros::qos;
use scoop_ros::runner::NodeRuntime;
use tch::Device;

#[derive(Parser, Debug)]
#[command(
    about = "Model node: kCMD (or a baseline) predictions for every grid action, conditioned on the episode"
)]
struct Args {
    /// Checkpoint folder (weights.safetensors + model.json), any method.
    #[arg(long, default_value = "checkpoints/kcmd-seed0")]
    checkpoint: PathBuf,
    /// The episode's support set, one JSON line per result.
    #[arg(long, default_value = "out/model_journal.jsonl")]
    journal: PathBuf,
    /// Folder with scoop.yaml and loop.yaml.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    device: String,
    #[arg(long, default_value = "/scoop")]
    namespace: String,
    #[arg(long, default_value = "model")]
    name: String,
    #[arg(long)]
    use_sim_time: bool,
}

fn main() {
    // Serves the predictions a checkpoint gives wherever it was trained.
    scoop_model::cpu::cap_instruction_sets();
    scoop_ros::node_main(run(Args::parse()));
}

fn device(s: &str) -> Result<Device> {
    Ok(match s {
        "cpu" => Device::Cpu,
        "cuda" => Device::Cuda(0),
        other => match other.strip_prefix("cuda:").and_then(|n| n.parse().ok()) {
            Some(n) => Device::Cuda(n),
            None => anyhow::bail!("--device {other:?}: cpu, cuda or cuda:N"),
        },
    })
}

async fn run(args: Args) -> Result<()> {
    let config: ModelNodeConfig = load_yaml_section(&args.config_dir.join("loop.yaml"), "model")?;
    let fq_name = format!("{}/{}", args.namespace.trim_end_matches('/'), args.name);
    let scoop: ScoopConfig =
        ParamFile::load(&args.config_dir.join("scoop.yaml"))?.get(&fq_name, "scoop")?;
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness)?;
    let device = device(&args.device)?;
    let (model, card) = checkpoint::load(&args.checkpoint, None, device)
        .map_err(|e: CheckpointError| anyhow::anyhow!(e))
        .with_context(|| format!("checkpoint {}", args.checkpoint.display()))?;
    let model_id = format!("{}@{}", card.method, args.checkpoint.display());
    let actions = GridActions::from_grid(&grid);
    let mut predictor = GridPredictor::new(
        model,
        actions,
        (card.patch.rows as usize, card.patch.cols as usize),
        config.keep_observations,
        Some(args.journal.clone()),
        device,
    )?;
    if !predictor.episode_id().is_empty() {
        log::info!(
            "resuming episode {:?} with {} results from {}",
            predictor.episode_id(),
            predictor.support().len(),
            args.journal.display()
        );
    }

    let mut rt = NodeRuntime::start(&args.namespace, &args.name, args.use_sim_time)?;
    let node = &mut rt.node;
    // Live batches only (volatile, the latest kept): a reader that joins a
    // 7.4 MB sample's stream late repairs it through RustDDS at a few KB/s
    // and is handed nothing newer until it is whole (seen in CI: a
    // restarted node stuck for minutes). What a restart needs of earlier
    // observations is in the spool; the observation it missed, the
    // planner captures anew.
    let patches = node.subscription::<PatchBatch>(
        topics::PATCHES,
        qos::default_qos().history(ros2_client::qos::History::KeepLast { depth: 1 }),
    )?;
    let results =
        node.subscription::<ScoopResult>(topics::RESULT, qos::latched_history_qos(RESULT_HISTORY))?;
    let episodes =
        node.subscription::<EpisodeStatus>(topics::EPISODE_STATUS, qos::latched_qos())?;
    let out = node.publisher::<ScoopPredictions>(topics::PREDICTIONS, qos::latched_qos())?;
    log::info!(
        "{model_id}: serving {} actions on {}",
        grid.len(),
        topics::PREDICTIONS
    );

    {
        let (patches, results, episodes) = (
            patches.async_stream(),
            results.async_stream(),
            episodes.async_stream(),
        );
        futures::pin_mut!(patches, results, episodes);
        loop {
            // What to predict now: the latest observation, and which one
            // is new (spooled once its predictions are out).
            let (predict, new_observation) = tokio::select! {
                _ = rt.shutdown.requested() => break,
                Some(m) = episodes.next() => match m {
                    Ok((status, _)) => (begin(&mut predictor, &status.episode_id)?, None),
                    Err(e) => { log::warn!("episode status unreadable: {e:?}"); (false, None) }
                },
                // A result of the latest observation needs no predictions:
                // the planner captures the next one, and it comes with them.
                Some(m) = results.next() => match m {
                    Ok((result, _)) => (
                        condition(&mut predictor, &result)?
                            && predictor.latest_observation() != Some(result.observation_id),
                        None,
                    ),
                    Err(e) => { log::warn!("result unreadable: {e:?}"); (false, None) }
                },
                Some(m) = patches.next() => match m {
                    Ok((batch, _)) => match tokio::task::block_in_place(|| observe(&mut predictor, &batch)) {
                        Ok(()) => (true, Some(batch.observation_id)),
                        Err(e) => { log::warn!("skipping patches: {e}"); (false, None) }
                    },
                    Err(e) => { log::warn!("patches unreadable: {e:?}"); (false, None) }
                },
            };
            if predict {
                if let Some(id) = predictor.latest_observation() {
                    let started = std::time::Instant::now();
                    // A new observation is spooled beside the prediction,
                    // and both are done before the predictions go out.
                    let predicted = tokio::task::block_in_place(|| {
                        std::thread::scope(|s| {
                            let job = match new_observation.map(|n| predictor.spool_job(n)) {
                                Some(Ok(Some(job))) => Some(s.spawn(move || {
                                    let started = std::time::Instant::now();
                                    let written = job.write();
                                    log::debug!(
                                        "spooled in {:.0} ms",
                                        started.elapsed().as_secs_f64() * 1e3
                                    );
                                    written
                                })),
                                Some(Err(e)) => return Err(e),
                                _ => None,
                            };
                            let p = predictor.predict(id);
                            match job.map(|j| j.join()) {
                                Some(Ok(Err(e))) => Err(e),
                                Some(Err(_)) => Err(ServingError::Observation {
                                    id,
                                    reason: "the spooling thread panicked".into(),
                                }),
                                _ => p,
                            }
                        })
                    });
                    match predicted {
                        Ok(p) => {
                            let msg = ScoopPredictions {
                                header: Header::new(rt.clock.now(), frames::TRAY),
                                observation_id: id,
                                episode_id: predictor.episode_id().to_string(),
                                model_id: model_id.clone(),
                                support_size: predictor.support().len() as u32,
                                std: p.std_cm3(),
                                mean: p.mean_cm3,
                            };
                            log::info!(
                                "observation {id}: predictions on {} results in {:.0} ms",
                                msg.support_size,
                                started.elapsed().as_secs_f64() * 1e3
                            );
                            if let Err(e) = out.async_publish(msg).await {
                                log::warn!("predictions not published: {e:?}");
                            }
                        }
                        Err(e) => log::warn!("observation {id}: {e}"),
                    }
                }
            }
        }
    }
    drop((patches, results, episodes, out));
    rt.finish().await;
    Ok(())
}

/// Keeps a PatchBatch's observation: every patch, or the changed ones on
/// top of the observation they name.
fn observe(predictor: &mut GridPredictor, batch: &PatchBatch) -> Result<()> {
    let started = std::time::Instant::now();
    let decoded = patches_from_batch(batch)?;
    let decode_s = started.elapsed().as_secs_f64();
    let id = batch.observation_id;
    let p = decoded.patches;
    let computed = match &decoded.delta {
        None => predictor.observe(id, p.rgb, p.depth)?,
        Some(d) => predictor.observe_changed(id, d.base, &d.index, &p.rgb, &p.depth)?,
    };
    log::info!(
        "observation {id}: {} patches{}, decoded in {:.0} ms; CNN on {computed} in {:.0} ms",
        p.count,
        match &decoded.delta {
            Some(d) => format!(" changed since {}", d.base),
            None => String::new(),
        },
        decode_s * 1e3,
        (started.elapsed().as_secs_f64() - decode_s) * 1e3
    );
    Ok(())
}

/// Results of an episode a late or restarted node can still read.
const RESULT_HISTORY: usize = 100;

/// A new episode id starts an empty support set; the journal's goes on.
fn begin(predictor: &mut GridPredictor, episode_id: &str) -> Result<bool> {
    if episode_id.is_empty() {
        return Ok(false);
    }
    let started = predictor.start_episode(episode_id)?;
    if started {
        log::info!("episode {episode_id:?}: an empty support set");
    }
    Ok(started)
}

/// Conditions on a result of the current episode (a result of another
/// starts that episode: the status may come after it). Journal errors
/// end the node: it must not acknowledge what it cannot keep.
fn condition(predictor: &mut GridPredictor, result: &ScoopResult) -> Result<bool> {
    let began = begin(predictor, &result.episode_id)?;
    let observed = ScoopStatus::from_code(result.status).is_some_and(ScoopStatus::is_observation);
    if !observed {
        return Ok(began);
    }
    let Ok(index) = usize::try_from(result.action.grid_index) else {
        log::warn!(
            "attempt {}: an action off the grid; not conditioned on",
            result.attempt
        );
        return Ok(began);
    };
    match predictor.condition(
        result.attempt,
        result.observation_id,
        index,
        result.volume_cm3 as f32,
    ) {
        Ok(added) => {
            if added {
                log::info!(
                    "attempt {}: conditioned on {:.1} cm^3 (support {})",
                    result.attempt,
                    result.volume_cm3,
                    predictor.support().len()
                );
            }
            Ok(began || added)
        }
        Err(e @ scoop_model::serving::ServingError::Journal { .. }) => Err(e.into()),
        Err(e) => {
            log::warn!("attempt {}: not conditioned on: {e}", result.attempt);
            Ok(began)
        }
    }
}
