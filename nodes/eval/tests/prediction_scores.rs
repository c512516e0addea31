//! The k-shot scores against a model whose predictive is known exactly:
//! mean 0 and variance s^2 for every scoop, on volumes drawn from N(0, 1).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_eval::experiments::{prediction_scores, TestTerrain};
use scoop_model::data::ScoopInputs;
use scoop_model::{Method, ModelConfig, ModelFile, Prediction, QueryBatch, Support, VolumeModel};
use tch::{nn, Device, Kind, Tensor};

struct Fixed {
    config: ModelConfig,
    vs: nn::VarStore,
    variance: f32,
}

impl VolumeModel for Fixed {
    fn method(&self) -> Method {
        Method::Cnp
    }
    scoop_model::store_accessors!();
    fn predict(
        &self,
        query: &QueryBatch,
        _: &Support,
    ) -> Result<Prediction, scoop_model::model::ModelError> {
        let q = query.action.size()[0] as usize;
        Ok(Prediction {
            mean_cm3: vec![0.0; q],
            variance_cm6: vec![self.variance; q],
        })
    }
    fn patch_features(&self, _: &Tensor) -> Option<Tensor> {
        None
    }
}

fn terrain(n: usize) -> TestTerrain {
    let mut r = ChaCha8Rng::seed_from_u64(1);
    // Standard normal volumes (Box-Muller).
    let volume_cm3: Vec<f32> = (0..n)
        .map(|_| {
            let (u, v): (f64, f64) = (r.random::<f64>().max(1e-12), r.random());
            ((-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()) as f32
        })
        .collect();
    TestTerrain {
        name: "normal".into(),
        composition: "single".into(),
        inputs: ScoopInputs {
            patches: Tensor::zeros([n as i64, 4, 2, 2], (Kind::Float, Device::Cpu)),
            action: Tensor::zeros([n as i64, 2], (Kind::Float, Device::Cpu)),
            location: Tensor::zeros([n as i64, 2], (Kind::Float, Device::Cpu)),
        },
        volume_cm3,
        actions: vec![],
        jammed: vec![],
        threshold_cm3: 0.0,
        successes: 0,
        scoopable: true,
    }
}

fn model(variance: f32) -> Fixed {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml");
    Fixed {
        config: ModelFile::load(&root).unwrap().model,
        vs: nn::VarStore::new(Device::Cpu),
        variance,
    }
}

#[test]
fn a_calibrated_predictive_scores_as_a_gaussian_should() {
    let t = terrain(4000);
    let s = prediction_scores(&model(1.0), &t, &[0, 5], 3000, 4, 7).unwrap();
    for score in &s {
        let (nll, c1, c2) = (
            score.nll.unwrap(),
            score.within_1sd.unwrap(),
            score.within_2sd.unwrap(),
        );
        // N(0,1) under N(0,1): NLL = 0.5 ln(2 pi) + 0.5 = 1.419; 68.3 % / 95.4 %.
        assert!((nll - 1.419).abs() < 0.05, "NLL {nll}");
        assert!(
            (c1 - 0.683).abs() < 0.02 && (c2 - 0.954).abs() < 0.01,
            "coverage {c1} {c2}"
        );
        // E|z| = sqrt(2 / pi) = 0.798.
        assert!(
            (score.mae_cm3 - 0.798).abs() < 0.03,
            "MAE {}",
            score.mae_cm3
        );
    }
}

#[test]
fn overconfidence_shows_as_low_coverage_and_high_nll_and_point_estimates_have_none() {
    let t = terrain(4000);
    let tight = &prediction_scores(&model(0.01), &t, &[0], 3000, 2, 7).unwrap()[0];
    // sd 0.1 around N(0,1) volumes: |z| <= 1 only for |v| <= 0.1 (8 %).
    assert!(tight.within_1sd.unwrap() < 0.12, "{tight:?}");
    assert!(tight.nll.unwrap() > 10.0, "{tight:?}");
    let point = &prediction_scores(&model(0.0), &t, &[0], 3000, 2, 7).unwrap()[0];
    assert_eq!(
        (point.nll, point.within_1sd, point.within_2sd),
        (None, None, None)
    );
    assert!(point.mae_cm3 > 0.7, "the MAE is still scored");
}
