//! Supervised training of a feature extractor + deep mean (SL, and each of
//! kCMD's mean models): MSE, Adam at `mean_lr`, flips + hue jitter + depth
//! noise, early stopping on a 10 % validation hold-out with patience 5.

use std::collections::BTreeMap;

use rand::seq::SliceRandom;
use rand::Rng;
use tch::nn::{self, OptimizerConfig};
use tch::{Kind, Reduction, Tensor};

use super::{restore, snapshot, EarlyStop, TrainError, TrainOutcome, TrainSetup};
use crate::checkpoint::CurvePoint;
use crate::data::{flip_where, jitter, ScoopSamples};
use crate::model::SlModel;
use crate::net::MeanNet;

/// L2 pull of `feature.*` variables towards fixed values (kCMD line 7).
pub struct Anchor {
    pub pairs: Vec<(Tensor, Tensor)>,
    pub coefficient: f64,
}

impl Anchor {
    /// Pairs `vs`'s `feature.*` variables with `reference`'s (detached).
    pub fn features(vs: &nn::VarStore, reference: &nn::VarStore, coefficient: f64) -> Self {
        let r = reference.variables();
        let mut pairs: Vec<(String, Tensor, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(k, _)| k.starts_with("feature."))
            .filter_map(|(k, v)| r.get(&k).map(|t| (k, v, t.detach().copy())))
            .collect();
        pairs.sort_by(|a, b| a.0.cmp(&b.0));
        Self {
            pairs: pairs.into_iter().map(|(_, v, t)| (v, t)).collect(),
            coefficient,
        }
    }

    fn penalty(&self) -> Tensor {
        let mut total = Tensor::from(0f32);
        for (v, t) in &self.pairs {
            total = total + (v - t).square().sum(Kind::Float);
        }
        total * self.coefficient
    }
}

/// Mean MSE of `net` over `samples` (no augmentation, no gradients).
pub fn evaluate_mse(net: &MeanNet, data: &ScoopSamples, samples: &[i64]) -> f64 {
    let _guard = tch::no_grad_guard();
    let mut total = 0.0;
    for chunk in samples.chunks(1024) {
        let idx = Tensor::from_slice(chunk).to_device(data.target.device());
        let x = data.inputs.select(&idx);
        let pred = net.forward(&x.patches, &x.action);
        let y = data.target.index_select(0, &idx);
        total += f64::try_from(pred.mse_loss(&y, Reduction::Sum)).unwrap_or(f64::NAN);
    }
    total / samples.len().max(1) as f64
}

/// Trains `net` (whose variables are all of `vs`) on `samples`, keeping the
/// weights of the best validation epoch. Returns that validation MSE.
#[allow(clippy::too_many_arguments)]
pub fn train_mean(
    net: &MeanNet,
    vs: &nn::VarStore,
    data: &ScoopSamples,
    samples: &[i64],
    anchor: Option<&Anchor>,
    stage: &str,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
    curve: &mut Vec<CurvePoint>,
) -> Result<f64, TrainError> {
    let t = setup.training;
    let mut shuffled = samples.to_vec();
    shuffled.shuffle(rng);
    let n_val = ((samples.len() as f64 * t.validation_fraction).round() as usize)
        .clamp(1, samples.len().saturating_sub(1));
    if samples.len() < 2 {
        return Err(TrainError::Data(format!(
            "{stage}: {} samples, need at least 2",
            samples.len()
        )));
    }
    let (val, train) = shuffled.split_at(n_val);
    let mut train = train.to_vec();
    let mut opt = nn::Adam::default().build(vs, t.mean_lr)?;
    let mut stop = EarlyStop::new(t.validation_patience);
    let mut best = snapshot(vs);
    let depth_sigma = t.depth_noise / setup.model.depth_scale;
    let device = data.target.device();
    for epoch in 1..=t.max_mean_epochs {
        train.shuffle(rng);
        let mut sum = 0.0;
        for chunk in train.chunks(t.batch_size) {
            let idx = Tensor::from_slice(chunk).to_device(device);
            let x = data.inputs.select(&idx);
            let flip = Tensor::rand([chunk.len() as i64], (Kind::Float, device)).lt(0.5);
            let patches = jitter(
                &flip_where(&x.patches, &flip),
                t.hue_jitter_deg,
                depth_sigma,
            );
            let y = data.target.index_select(0, &idx);
            let mse = net
                .forward(&patches, &x.action)
                .mse_loss(&y, Reduction::Mean);
            sum += f64::try_from(&mse)? * chunk.len() as f64;
            let loss = match anchor {
                Some(a) => mse + a.penalty(),
                None => mse,
            };
            opt.backward_step(&loss);
        }
        let train_loss = sum / train.len().max(1) as f64;
        let val_loss = evaluate_mse(net, data, val);
        curve.push(CurvePoint {
            stage: stage.to_string(),
            epoch,
            train_loss,
            val_loss: Some(val_loss),
        });
        setup.progress.set_message(format!(
            "{stage} epoch {epoch}: train {train_loss:.4} val {val_loss:.4}"
        ));
        setup.progress.tick();
        if stop.record(epoch, val_loss) {
            best = snapshot(vs);
        }
        if stop.should_stop() {
            break;
        }
    }
    restore(vs, &best)?;
    log::info!(
        "{stage}: best validation MSE {:.4} at epoch {}",
        stop.best,
        stop.best_epoch
    );
    Ok(stop.best)
}

/// SL's training, which kCMD's line 2 shares: `model`'s feature extractor
/// and mean on every sample of every task, unanchored. Returns the
/// validation MSE.
pub(super) fn train_sl_mean(
    model: &SlModel,
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
    curve: &mut Vec<CurvePoint>,
) -> Result<f64, TrainError> {
    train_mean(
        &model.mean_net,
        &model.vs,
        data,
        &all_samples(data),
        None,
        "mean",
        setup,
        rng,
        curve,
    )
}

fn all_samples(data: &ScoopSamples) -> Vec<i64> {
    (0..data.len() as i64).collect()
}

pub(super) fn train_sl(
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
) -> Result<TrainOutcome, TrainError> {
    let p = super::patch_size(data);
    let model = SlModel::new(setup.model, p.rows, p.cols, setup.device);
    let mut curve = Vec::new();
    let val = train_sl_mean(&model, data, setup, rng, &mut curve)?;
    let mut metrics = BTreeMap::new();
    metrics.insert("mean_validation_mse".into(), val);
    metrics.insert(
        "train_mse".into(),
        evaluate_mse(&model.mean_net, data, &all_samples(data)),
    );
    Ok(TrainOutcome {
        model: Box::new(model),
        curve,
        splits: vec![],
        metrics,
    })
}
