//! Per-task meta-training baselines: DKMT, CNP, iMAML. Each epoch visits
//! every task once in random order (one task per batch); early stopping on
//! the epoch's training loss with patience `train_loss_patience`; random
//! flips as augmentation.

use std::collections::BTreeMap;

use rand::seq::SliceRandom;
use rand::Rng;
use tch::nn::{self, OptimizerConfig};
use tch::{Kind, Reduction, Tensor};

use super::{per_task_epochs, TrainError, TrainOutcome, TrainSetup};
use crate::data::{flip_where, ScoopInputs, ScoopSamples};
use crate::model::{CnpModel, DeepKernelGp, ImamlModel, Method};

/// Task `t`'s scoops, and their indices in random order (to split into
/// context / support and query).
fn shuffled_task(
    data: &ScoopSamples,
    t: usize,
    rng: &mut (impl Rng + ?Sized),
) -> (ScoopInputs, Tensor, Vec<i64>) {
    let (x, y) = data.task(t);
    let mut idx: Vec<i64> = (0..x.len()).collect();
    idx.shuffle(rng);
    (x, y, idx)
}

fn flipped(x: &ScoopInputs) -> Tensor {
    let flip = Tensor::rand([x.len()], (Kind::Float, x.patches.device())).lt(0.5);
    flip_where(&x.patches, &flip)
}

/// DKMT (Fortuin et al.): feature extractor, deep mean and deep kernel
/// jointly, minimising each task's NLML.
pub(super) fn train_dkmt(
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
) -> Result<TrainOutcome, TrainError> {
    let p = super::patch_size(data);
    let model = DeepKernelGp::new(Method::Dkmt, setup.model, p.rows, p.cols, setup.device);
    let mut opt = model.optimizer(setup.training)?;
    let mut curve = Vec::new();
    let loss = per_task_epochs(
        "meta",
        &model.vs,
        data.tasks.len(),
        setup,
        rng,
        &mut curve,
        |t, _| {
            let (x, y) = data.task(t);
            let f = model.mean_net.feature.forward(&flipped(&x));
            let m = model.mean_net.mean_from_features(&f, &x.action);
            let z = model.kernel.embed(&f, &x.action);
            let loss = model.kernel.nlml_per_point(&z, &y, &m)?;
            let v = f64::try_from(&loss)?;
            opt.backward_step(&loss);
            Ok(v)
        },
    )?;
    let mut metrics = BTreeMap::from([("nlml_per_point".to_string(), loss)]);
    for (name, v) in model.kernel.hyperparameters()? {
        metrics.insert(name.into(), v);
    }
    Ok(TrainOutcome {
        model: Box::new(model),
        curve,
        splits: vec![],
        metrics,
    })
}

/// CNP: per task a random context of 0..=cnp_max_context scoops; Gaussian
/// NLL on all of the task's scoops.
pub(super) fn train_cnp(
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
) -> Result<TrainOutcome, TrainError> {
    let p = super::patch_size(data);
    let model = CnpModel::new(setup.model, p.rows, p.cols, setup.device);
    let mut opt = nn::Adam::default().build(&model.vs, setup.training.mean_lr)?;
    let mut curve = Vec::new();
    let max_ctx = setup.training.cnp_max_context;
    let loss = per_task_epochs(
        "meta",
        &model.vs,
        data.tasks.len(),
        setup,
        rng,
        &mut curve,
        |t, rng| {
            let (x, y, idx) = shuffled_task(data, t, rng);
            let n = idx.len();
            let k = rng.random_range(0..=max_ctx.min(n - 1));
            let ctx = Tensor::from_slice(&idx[..k]).to_device(y.device());
            let f = model.feature.forward(&flipped(&x));
            let (mean, var) = model.forward(
                &f.index_select(0, &ctx),
                &x.action.index_select(0, &ctx),
                &y.index_select(0, &ctx),
                &f,
                &x.action,
            );
            let nll = ((&var * (2.0 * std::f64::consts::PI)).log() * 0.5
                + (&y - mean).square() / (var * 2.0))
                .mean(Kind::Float);
            let v = f64::try_from(&nll)?;
            opt.backward_step(&nll);
            Ok(v)
        },
    )?;
    Ok(TrainOutcome {
        model: Box::new(model),
        curve,
        splits: vec![],
        metrics: BTreeMap::from([("nll_per_point".to_string(), loss)]),
    })
}

fn dot(a: &[Tensor], b: &[Tensor]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::try_from((x * y).sum(Kind::Double)).unwrap_or(f64::NAN))
        .sum()
}

/// iMAML: per task a support of 1..=imaml_max_support scoops and a query
/// of imaml_query others; inner proximal GD from theta; the implicit
/// meta-gradient `(I + H/lambda)^-1 grad L_query(phi)` by conjugate
/// gradients on Hessian-vector products of the support loss at phi.
pub(super) fn train_imaml(
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
) -> Result<TrainOutcome, TrainError> {
    let p = super::patch_size(data);
    let t = setup.training;
    let model = ImamlModel::new(setup.model, t, p.rows, p.cols, setup.device);
    let mut opt = nn::Adam::default().build(&model.vs, t.imaml_outer_lr())?;
    let theta = model.vs.trainable_variables();
    let mut curve = Vec::new();
    let loss = per_task_epochs(
        "meta",
        &model.vs,
        data.tasks.len(),
        setup,
        rng,
        &mut curve,
        |task, rng| {
            let (x, y, idx) = shuffled_task(data, task, rng);
            let n = idx.len();
            let k = rng.random_range(1..=t.imaml_max_support.min(n - 1));
            let q = t.imaml_query.min(n - k);
            let dev = y.device();
            let (s_idx, q_idx) = (
                Tensor::from_slice(&idx[..k]).to_device(dev),
                Tensor::from_slice(&idx[k..k + q]).to_device(dev),
            );
            let mut sx = x.select(&s_idx);
            sx.patches = flipped(&sx);
            let mut qx = x.select(&q_idx);
            qx.patches = flipped(&qx);
            let (sy, qy) = (y.index_select(0, &s_idx), y.index_select(0, &q_idx));
            let (phi_vs, phi) = model.fast_copy()?;
            model.adapt(&phi_vs, &phi, &sx, &sy)?;
            let params = phi_vs.trainable_variables();
            let q_loss = phi
                .forward(&qx.patches, &qx.action)
                .mse_loss(&qy, Reduction::Mean);
            let value = f64::try_from(&q_loss)?;
            log::debug!(
                "imaml task {task}: support {k}, query {q}, query MSE after adaptation {value}"
            );
            let g = Tensor::f_run_backward(&[&q_loss], &params, false, false)?;
            // Conjugate gradients on A v = v + H v / lambda.
            let s_loss = phi
                .forward(&sx.patches, &sx.action)
                .mse_loss(&sy, Reduction::Mean);
            let grads = Tensor::f_run_backward(&[&s_loss], &params, true, true)?;
            let hvp = |v: &[Tensor]| -> Result<Vec<Tensor>, TrainError> {
                let inner = grads
                    .iter()
                    .zip(v)
                    .map(|(a, b)| (a * b).sum(Kind::Float))
                    .fold(Tensor::from(0f32), |s, x| s + x);
                let hv = Tensor::f_run_backward(&[&inner], &params, true, false)?;
                Ok(v.iter()
                    .zip(hv)
                    .map(|(v, h)| v + h / t.imaml_lambda)
                    .collect())
            };
            let mut xs: Vec<Tensor> = g.iter().map(|gi| gi.zeros_like()).collect();
            let mut r: Vec<Tensor> = g.iter().map(|gi| gi.copy()).collect();
            let mut d: Vec<Tensor> = r.iter().map(|ri| ri.copy()).collect();
            let mut rr = dot(&r, &r);
            let mut first = true;
            for _ in 0..t.imaml_cg_steps {
                if rr < 1e-20 {
                    break;
                }
                let ad = hvp(&d)?;
                let curvature = dot(&d, &ad);
                // The support loss of a ReLU net need not be convex, so A can be
                // indefinite or near-singular, where CG steps explode. With H >= 0,
                // d^T A d >= |d|^2; stop once a direction has much less curvature,
                // falling back to the first-order gradient if none was taken.
                if !(curvature > 0.1 * dot(&d, &d)) {
                    if first {
                        xs = g.iter().map(|gi| gi.copy()).collect();
                    }
                    break;
                }
                first = false;
                let alpha = rr / curvature;
                for i in 0..xs.len() {
                    xs[i] = &xs[i] + &d[i] * alpha;
                    r[i] = &r[i] - &ad[i] * alpha;
                }
                let rr_new = dot(&r, &r);
                let beta = rr_new / rr;
                for i in 0..d.len() {
                    d[i] = &r[i] + &d[i] * beta;
                }
                rr = rr_new;
            }
            if !dot(&xs, &xs).is_finite() {
                log::warn!(
                    "imaml task {task}: non-finite implicit gradient, using the first-order one"
                );
                xs = g.iter().map(|gi| gi.copy()).collect();
            }
            if !value.is_finite() || !dot(&xs, &xs).is_finite() {
                log::warn!(
                    "imaml task {task}: non-finite query loss or gradient; meta-update skipped"
                );
                return Ok(value);
            }
            // theta's gradient := the implicit meta-gradient (surrogate <theta, x>).
            let meta: Vec<Tensor> = xs.iter().map(|v| v.detach()).collect();
            let surrogate = theta
                .iter()
                .zip(&meta)
                .map(|(a, b)| (a * b).sum(Kind::Float))
                .fold(Tensor::from(0f32), |s, x| s + x);
            opt.backward_step(&surrogate);
            Ok(value)
        },
    )?;
    Ok(TrainOutcome {
        model: Box::new(model),
        curve,
        splits: vec![],
        metrics: BTreeMap::from([("query_mse_after_adaptation".to_string(), loss)]),
    })
}
