//! The deployment's acquisition: UCB and Reach choose differently where
//! they should, SL stays greedy, and a policy without a model is refused.

use scoop_eval::experiments::{deploy, Acquisition, TestTerrain};
use scoop_model::data::ScoopInputs;
use scoop_model::{Method, ModelConfig, ModelFile, Prediction, QueryBatch, Support, VolumeModel};
use scoop_planner::Policy;
use tch::{nn, Device, Kind, Tensor};

/// The same mean and std per scoop whatever the support.
struct Table {
    method: Method,
    config: ModelConfig,
    vs: nn::VarStore,
    mean: Vec<f32>,
    std: Vec<f32>,
}

impl VolumeModel for Table {
    fn method(&self) -> Method {
        self.method
    }
    scoop_model::store_accessors!();
    fn predict(
        &self,
        _: &QueryBatch,
        _: &Support,
    ) -> Result<Prediction, scoop_model::model::ModelError> {
        Ok(Prediction {
            mean_cm3: self.mean.clone(),
            variance_cm6: self.std.iter().map(|s| s * s).collect(),
        })
    }
    fn patch_features(&self, _: &Tensor) -> Option<Tensor> {
        None
    }
}

fn table(method: Method) -> Table {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml");
    Table {
        method,
        config: ModelFile::load(&root).unwrap().model,
        vs: nn::VarStore::new(Device::Cpu),
        // Scoop 0: probably short of B = 100 but may overshoot it; scoop 1:
        // surely just over it; scoop 2: nothing.
        mean: vec![80.0, 110.0, 10.0],
        std: vec![30.0, 1.0, 1.0],
    }
}

fn terrain() -> TestTerrain {
    let zeros = |shape: &[i64]| Tensor::zeros(shape, (Kind::Float, Device::Cpu));
    TestTerrain {
        name: "two ways".into(),
        composition: "single".into(),
        inputs: ScoopInputs {
            patches: zeros(&[3, 4, 2, 2]),
            action: zeros(&[3, 2]),
            location: zeros(&[3, 3]),
        },
        volume_cm3: vec![50.0, 120.0, 0.0],
        threshold_cm3: 100.0,
        successes: 1,
        scoopable: true,
    }
}

#[test]
fn reach_takes_the_sure_scoop_over_b_where_ucb_takes_the_hopeful_one() {
    let t = terrain();
    let reach = Acquisition {
        adaptive: Policy::Reach,
        gamma: 2.0,
    };
    // UCB: 80 + 2 x 30 = 140 beats 112, so it tries scoop 0 first.
    let ucb = deploy(&table(Method::Kcmd), &t, Acquisition::PAPER).unwrap();
    assert_eq!((ucb.attempts, &ucb.chosen[..]), (2, &[0, 1][..]));
    // Reach: scoop 1 is over B with near certainty.
    let r = deploy(&table(Method::Kcmd), &t, reach).unwrap();
    assert_eq!((r.attempts, &r.chosen[..]), (1, &[1][..]));
    // SL stays greedy on the mean whatever the acquisition.
    let sl = deploy(&table(Method::Sl), &t, reach).unwrap();
    assert_eq!(sl.chosen[..], [1]);
    let e = deploy(
        &table(Method::Kcmd),
        &t,
        Acquisition {
            adaptive: Policy::VolMax,
            gamma: 2.0,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("policy volmax does not score with a model"),
        "{e}"
    );
}
