//! kCMD, Algorithm 1: theta_f, theta_m by supervised learning on all tasks;
//! K folds, each splitting the tasks into a mean split (near a random
//! reference task) and a kernel split (far from it); per fold a fresh
//! feature extractor + mean trained on the mean split with an L2 pull
//! towards theta_f; its residuals on the kernel split; then the deep kernel
//! meta-trained by per-task NLML on every fold's residuals, each task batch
//! embedded by its own fold's frozen feature extractor.

use std::collections::BTreeMap;

use rand::Rng;
use tch::nn::{self, OptimizerConfig};
use tch::{Kind, Tensor};

use super::mean::{evaluate_mse, train_mean, train_sl_mean, Anchor};
use super::splits::{draw_split, SplitRule};
use super::{copy_shared, per_task_epochs, TrainError, TrainOutcome, TrainSetup};
use crate::checkpoint::{CurvePoint, FoldSplit};
use crate::data::ScoopSamples;
use crate::model::{DeepKernelGp, Method, SlModel};
use crate::net::MeanNet;
use crate::transport::{pairwise_divergences, SinkhornConfig, TaskFeatures};

/// One task's residuals under one fold's mean model, with the fold's
/// (frozen) features of the plain and the mirrored patches.
pub struct KernelTask {
    pub features: Tensor,
    pub features_flipped: Tensor,
    pub action: Tensor,
    pub location: Tensor,
    pub residual: Tensor,
}

/// Sinkhorn divergences between the tasks of `data` with the paper's cost.
/// The patch bytes are recovered exactly from the model's RGB scaling.
pub fn task_distances(
    data: &ScoopSamples,
    depth_scale: f64,
    config: &SinkhornConfig,
) -> Result<Vec<Vec<f64>>, TrainError> {
    let p = data.inputs.patches.to_device(tch::Device::Cpu);
    let s = p.size();
    let (rows, cols) = (s[2] as usize, s[3] as usize);
    let rgb: Vec<f32> = Vec::try_from(
        ((p.narrow(1, 0, 3) + 0.5) * 255.0)
            .round()
            .permute([0, 2, 3, 1])
            .contiguous()
            .flatten(0, -1),
    )?;
    let rgb: Vec<u8> = rgb.into_iter().map(|v| v.clamp(0.0, 255.0) as u8).collect();
    let depth: Vec<f32> =
        Vec::try_from((p.select(1, 3) * depth_scale).contiguous().flatten(0, -1))?;
    let features = TaskFeatures::new(rows, cols, &rgb, &depth, &data.actions, &data.volume_cm3);
    let c = features.normalisers();
    let clouds: Vec<_> = data
        .tasks
        .iter()
        .map(|t| {
            features.cloud(
                &t.samples.iter().map(|&i| i as usize).collect::<Vec<_>>(),
                c,
            )
        })
        .collect();
    Ok(pairwise_divergences(&clouds, config))
}

fn samples_of(data: &ScoopSamples, tasks: &[usize]) -> Vec<i64> {
    tasks
        .iter()
        .flat_map(|&t| data.tasks[t].samples.iter().copied())
        .collect()
}

fn collect_residuals(net: &MeanNet, data: &ScoopSamples, tasks: &[usize]) -> Vec<KernelTask> {
    let _guard = tch::no_grad_guard();
    tasks
        .iter()
        .map(|&t| {
            let (x, y) = data.task(t);
            let f = net.feature.forward(&x.patches);
            let residual = y - net.mean_from_features(&f, &x.action);
            KernelTask {
                features_flipped: net.feature.forward(&x.patches.flip([3])),
                features: f,
                action: x.action,
                location: x.location,
                residual,
            }
        })
        .collect()
}

/// Meta-trains `model.kernel` on `tasks` (Eq. NLML, one task per batch).
pub fn train_kernel(
    model: &DeepKernelGp,
    tasks: &[KernelTask],
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
    curve: &mut Vec<CurvePoint>,
) -> Result<f64, TrainError> {
    // Only the kernel's variables see gradients here: features are precomputed.
    let mut opt = nn::Adam::default().build(&model.vs, setup.training.kernel_lr)?;
    per_task_epochs(
        "kernel",
        &model.vs,
        tasks.len(),
        setup,
        rng,
        curve,
        |i, _| {
            let task = &tasks[i];
            let n = task.residual.size()[0];
            let flip = Tensor::rand([n, 1], (Kind::Float, task.residual.device())).lt(0.5);
            let f = task.features_flipped.where_self(&flip, &task.features);
            let z = model.kernel.kernel_inputs(
                &model.kernel.embed(&f, &task.action),
                &task.location,
                &task.action,
            );
            let loss =
                model
                    .kernel
                    .nlml_per_point(&z, &task.residual, &task.residual.zeros_like())?;
            let value = f64::try_from(&loss)?;
            opt.backward_step(&loss);
            Ok(value)
        },
    )
}

pub(super) fn train_kcmd(
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
    rule: SplitRule,
    method: Method,
    rng: &mut impl Rng,
) -> Result<TrainOutcome, TrainError> {
    let p = super::patch_size(data);
    let mut curve = Vec::new();
    let mut metrics = BTreeMap::new();
    // Line 2: theta_f, theta_m on all tasks (or the same seed's SL model).
    let sl = SlModel::new(setup.model, p.rows, p.cols, setup.device);
    match setup.pretrained_mean {
        Some(pre) if pre.method() == Method::Sl => {
            copy_shared(&sl.vs, pre.var_store())?;
        }
        Some(pre) => {
            return Err(TrainError::Data(format!(
                "pretrained mean must be an sl model, got {}",
                pre.method()
            )))
        }
        None => {
            let val = train_sl_mean(&sl, data, setup, rng, &mut curve)?;
            metrics.insert("mean_validation_mse".into(), val);
        }
    }
    let computed;
    let distances = match (rule, setup.distances) {
        (SplitRule::OptimalTransport, None) => {
            setup
                .progress
                .set_message("Sinkhorn divergences between tasks");
            computed = task_distances(data, setup.model.depth_scale, &SinkhornConfig::default())?;
            Some(computed.as_slice())
        }
        (_, d) => d,
    };
    let materials: Vec<Vec<String>> = data.tasks.iter().map(|t| t.materials.clone()).collect();
    let mut residuals = Vec::new();
    let mut splits = Vec::new();
    let mut fold_val = Vec::new();
    for k in 0..setup.training.folds {
        let split = draw_split(rule, distances, &materials, rng).ok_or_else(|| {
            TrainError::Data(format!(
                "fold {k}: cannot split {} tasks by {rule:?}",
                data.tasks.len()
            ))
        })?;
        let fold = SlModel::new(setup.model, p.rows, p.cols, setup.device);
        let anchor = Anchor::features(&fold.vs, &sl.vs, setup.training.fold_l2);
        let stage = format!("fold{k}-mean");
        let val = train_mean(
            &fold.mean_net,
            &fold.vs,
            data,
            &samples_of(data, &split.mean),
            Some(&anchor),
            &stage,
            setup,
            rng,
            &mut curve,
        )?;
        fold_val.push(val);
        let kernel_mse = evaluate_mse(&fold.mean_net, data, &samples_of(data, &split.kernel));
        log::info!("fold {k}: mean split {} tasks (val MSE {val:.4}), kernel split {} tasks (MSE {kernel_mse:.4})", split.mean.len(), split.kernel.len());
        metrics.insert(format!("fold{k}_kernel_split_mse"), kernel_mse);
        residuals.extend(collect_residuals(&fold.mean_net, data, &split.kernel));
        let name = |ts: &[usize]| ts.iter().map(|&t| data.tasks[t].name.clone()).collect();
        splits.push(FoldSplit {
            reference: data.tasks[split.reference].name.clone(),
            mean_tasks: name(&split.mean),
            kernel_tasks: name(&split.kernel),
        });
    }
    // Lines 10-12: the kernel on all residuals, then theta_f, theta_m back.
    let model = DeepKernelGp::new(method, setup.model, p.rows, p.cols, setup.device);
    copy_shared(&model.vs, &sl.vs)?;
    let nlml = train_kernel(&model, &residuals, setup, rng, &mut curve)?;
    metrics.insert("kernel_nlml_per_point".into(), nlml);
    metrics.insert(
        "fold_mean_validation_mse".into(),
        fold_val.iter().sum::<f64>() / fold_val.len().max(1) as f64,
    );
    for (name, v) in model.kernel.hyperparameters()? {
        metrics.insert(name.into(), v);
    }
    Ok(TrainOutcome {
        model: Box::new(model),
        curve,
        splits,
        metrics,
    })
}
