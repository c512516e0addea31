//! NLML and its gradients against an independent NumPy/SciPy implementation
//! of the textbook equations (goldens from scripts/make_gp_goldens.py).

use scoop_model::{negative_log_marginal_likelihood, ExtraTerms};
use serde::Deserialize;
use tch::{Kind, Tensor};

#[derive(Deserialize)]
struct Case {
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
    mean: Vec<f64>,
    lengthscale: f64,
    outputscale: f64,
    noise: f64,
    nlml: f64,
    grad_lengthscale: f64,
    grad_outputscale: f64,
    grad_noise: f64,
    grad_mean: Vec<f64>,
}

#[derive(Deserialize)]
struct Goldens {
    cases: Vec<Case>,
}

fn leaf(values: &[f64], shape: &[i64]) -> Tensor {
    Tensor::from_slice(values)
        .view(shape)
        .set_requires_grad(true)
}

fn assert_close(what: &str, ours: f64, reference: f64) {
    let tol = 1e-8 * reference.abs().max(1.0);
    assert!(
        (ours - reference).abs() <= tol,
        "{what}: ours {ours}, NumPy {reference} (tol {tol})"
    );
}

#[test]
fn nlml_and_gradients_match_numpy() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/gp_nlml.json"
    ))
    .unwrap();
    let goldens: Goldens = serde_json::from_str(&text).unwrap();
    assert_eq!(goldens.cases.len(), 3);
    for (i, c) in goldens.cases.iter().enumerate() {
        let n = c.x.len() as i64;
        let d = c.x[0].len() as i64;
        let flat: Vec<f64> = c.x.iter().flatten().copied().collect();
        let x = leaf(&flat, &[n, d]);
        let y = Tensor::from_slice(&c.y);
        let mean = leaf(&c.mean, &[n]);
        let l = leaf(&[c.lengthscale], &[]);
        let s = leaf(&[c.outputscale], &[]);
        let noise = leaf(&[c.noise], &[]);
        let nlml =
            negative_log_marginal_likelihood(&x, &y, &mean, &l, &s, &noise, ExtraTerms::default())
                .unwrap();
        assert_eq!(nlml.kind(), Kind::Double);
        assert_close(
            &format!("case {i} nlml"),
            f64::try_from(&nlml).unwrap(),
            c.nlml,
        );
        nlml.backward();
        assert_close(
            &format!("case {i} d/dlengthscale"),
            f64::try_from(l.grad()).unwrap(),
            c.grad_lengthscale,
        );
        assert_close(
            &format!("case {i} d/doutputscale"),
            f64::try_from(s.grad()).unwrap(),
            c.grad_outputscale,
        );
        assert_close(
            &format!("case {i} d/dnoise"),
            f64::try_from(noise.grad()).unwrap(),
            c.grad_noise,
        );
        let grad_mean: Vec<f64> = Vec::try_from(mean.grad()).unwrap();
        for (j, (g, r)) in grad_mean.iter().zip(&c.grad_mean).enumerate() {
            assert_close(&format!("case {i} d/dmean[{j}]"), *g, *r);
        }
    }
}

#[test]
fn a_few_adam_steps_lower_the_nlml() {
    // The training loop later issues build on: raw parameters, softplus
    // constraints, Adam. Fitting hyperparameters must reduce the loss.
    tch::manual_seed(0);
    let vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let root = vs.root();
    let raw_l = root.zeros("raw_lengthscale", &[]);
    let raw_s = root.zeros("raw_outputscale", &[]);
    let raw_n = root.zeros("raw_noise", &[]);
    let x = Tensor::linspace(-3.0, 3.0, 30, (Kind::Float, tch::Device::Cpu)).unsqueeze(-1);
    let y = x.squeeze_dim(-1).sin() * 2.0;
    let mean = Tensor::zeros([30], (Kind::Float, tch::Device::Cpu));
    let mut opt = tch::nn::OptimizerConfig::build(tch::nn::Adam::default(), &vs, 1e-1).unwrap();
    let loss = |raw_l: &Tensor, raw_s: &Tensor, raw_n: &Tensor| {
        negative_log_marginal_likelihood(
            &x,
            &y,
            &mean,
            &scoop_model::softplus_positive(raw_l, 0.0),
            &scoop_model::softplus_positive(raw_s, 0.0),
            &scoop_model::softplus_positive(raw_n, 1e-4),
            ExtraTerms::default(),
        )
        .unwrap()
    };
    let first = f64::try_from(loss(&raw_l, &raw_s, &raw_n)).unwrap();
    for _ in 0..50 {
        let l = loss(&raw_l, &raw_s, &raw_n);
        opt.backward_step(&l);
    }
    let last = f64::try_from(loss(&raw_l, &raw_s, &raw_n)).unwrap();
    assert!(last < first - 5.0, "NLML went from {first} to {last}");
}

#[derive(Deserialize)]
struct PosteriorCase {
    xs: Vec<Vec<f64>>,
    residual: Vec<f64>,
    xq: Vec<Vec<f64>>,
    lengthscale: f64,
    outputscale: f64,
    noise: f64,
    mean: Vec<f64>,
    variance: Vec<f64>,
}

#[derive(Deserialize)]
struct PosteriorGoldens {
    posterior: Vec<PosteriorCase>,
}

fn matrix(rows: &[Vec<f64>]) -> Tensor {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Tensor::from_slice(&flat).view([rows.len() as i64, rows[0].len() as i64])
}

#[test]
fn posterior_mean_and_variance_match_numpy() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/gp_nlml.json"
    ))
    .unwrap();
    let goldens: PosteriorGoldens = serde_json::from_str(&text).unwrap();
    assert_eq!(goldens.posterior.len(), 3);
    for (i, c) in goldens.posterior.iter().enumerate() {
        let s = |v: f64| Tensor::from(v);
        let (mean, var) = scoop_model::posterior(
            &matrix(&c.xs),
            &Tensor::from_slice(&c.residual),
            &matrix(&c.xq),
            &s(c.lengthscale),
            &s(c.outputscale),
            &s(c.noise),
            ExtraTerms::default(),
        )
        .unwrap();
        let mean: Vec<f64> = Vec::try_from(mean).unwrap();
        let var: Vec<f64> = Vec::try_from(var).unwrap();
        for (j, (ours, reference)) in mean.iter().zip(&c.mean).enumerate() {
            assert!(
                (ours - reference).abs() <= 1e-5 * reference.abs().max(1.0),
                "case {i} mean[{j}]: {ours} vs {reference}"
            );
        }
        for (j, (ours, reference)) in var.iter().zip(&c.variance).enumerate() {
            assert!(
                (ours - reference).abs() <= 1e-5 * reference.abs().max(1.0),
                "case {i} var[{j}]: {ours} vs {reference}"
            );
        }
    }
}
