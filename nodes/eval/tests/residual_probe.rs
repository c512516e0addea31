//! The residual study's probe of what a model believes: for a GP, one
//! scoop observed a prior sd above its mean moves another's mean by the
//! two noisy observations' correlation, in the other's prior sd; a model
//! that does not adapt believes nothing.

use scoop_eval::experiments::TestTerrain;
use scoop_eval::residuals::{terrain_pairs, ResidualStudy};
use scoop_model::data::ScoopInputs;
use scoop_model::model::SlModel;
use scoop_model::{rbf_kernel, DeepKernelGp, Method, ModelFile, VolumeModel};
use tch::{Device, Kind, Tensor};

const N: usize = 6;

fn terrain() -> (TestTerrain, Vec<[f32; 5]>) {
    tch::manual_seed(11);
    let actions: Vec<[f32; 5]> = (0..N)
        .map(|i| {
            [
                0.3 + 0.01 * i as f32,
                0.2,
                0.0,
                0.03 + 0.01 * (i % 3) as f32,
                (i % 2) as f32,
            ]
        })
        .collect();
    let config = ModelFile::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
    )
    .unwrap()
    .model;
    let depth: Vec<f32> = actions.iter().map(|a| a[3]).collect();
    let stiff: Vec<f32> = actions.iter().map(|a| a[4]).collect();
    let inputs = ScoopInputs {
        patches: Tensor::rand([N as i64, 4, 32, 32], (Kind::Float, Device::Cpu)) - 0.5,
        action: scoop_model::data::action_features(&depth, &stiff, &config),
        location: scoop_model::data::location_tensor(
            &actions
                .iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect::<Vec<_>>(),
        ),
    };
    let terrain = TestTerrain {
        name: "probe".into(),
        composition: "single".into(),
        inputs,
        volume_cm3: (0..N).map(|i| 10.0 * i as f32).collect(),
        actions: vec![],
        jammed: vec![],
        threshold_cm3: 30.0,
        successes: 2,
        scoopable: true,
    };
    (terrain, actions)
}

#[test]
fn a_gp_believes_its_kernel_and_sl_believes_nothing() {
    tch::set_num_threads(1);
    let file = ModelFile::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
    )
    .unwrap();
    let (terrain, actions) = terrain();
    tch::manual_seed(3);
    let gp = DeepKernelGp::new(Method::Kcmd, &file.model, 32, 32, Device::Cpu);
    let pairs = terrain_pairs(&gp, &terrain, &actions, &[0; N]).unwrap();
    let implied = pairs.implied.as_ref().expect("kCMD adapts");
    // The kernel's correlation of the two noisy observations, by hand.
    let _guard = tch::no_grad_guard();
    let f = gp.mean_net.feature.forward(&terrain.inputs.patches);
    let z = gp
        .kernel
        .embed(&f, &terrain.inputs.action)
        .to_kind(Kind::Double);
    let d = |t: Tensor| t.to_kind(Kind::Double);
    let k = rbf_kernel(
        &z,
        &z,
        &d(gp.kernel.lengthscale()),
        &d(gp.kernel.outputscale()),
    ) + Tensor::eye(N as i64, (Kind::Double, Device::Cpu)) * d(gp.kernel.noise());
    let k: Vec<f64> = Vec::try_from(k.flatten(0, -1)).unwrap();
    let noise = f64::try_from(gp.kernel.noise()).unwrap();
    for i in 0..N {
        for j in 0..N {
            // Off the diagonal the correlation of two noisy observations;
            // on it the observed scoop's own latent mean moves by s / (s + noise).
            let noise = if i == j { noise } else { 0.0 };
            let expected = (k[i * N + j] - noise) / (k[i * N + i] * k[j * N + j]).sqrt();
            assert!(
                (implied[i][j] - expected).abs() < 1e-3,
                "pair ({i}, {j}): probe {} against the kernel's {expected}",
                implied[i][j]
            );
        }
    }
    // The 0-shot means and sds are the model's own.
    assert_eq!(pairs.scoops.len(), N);
    assert!(pairs.scoops.iter().all(|s| s.sd0_cm3 > 0.0));
    let at = pairs.scoops[2].xy_m;
    assert!(
        (at[0] - 0.32).abs() < 1e-6 && (at[1] - 0.2).abs() < 1e-6,
        "{at:?}"
    );
    let mut study = ResidualStudy::default();
    study.add(&pairs);
    assert_eq!(study.terrains, 1);
    // Six scoops 1 cm apart in a row: 15 pairs, all binned.
    let binned: usize = study.by_distance.iter().map(|b| b.pairs()).sum();
    assert_eq!(binned, N * (N - 1) / 2);

    let sl = SlModel::new(&file.model, 32, 32, Device::Cpu);
    assert_eq!(sl.method(), Method::Sl);
    let pairs = terrain_pairs(&sl, &terrain, &actions, &[0; N]).unwrap();
    assert!(pairs.implied.is_none());
    // A mismatched action list is refused with the terrain's name.
    let err = terrain_pairs(&sl, &terrain, &actions[..2], &[0; N]).unwrap_err();
    assert!(
        err.to_string().contains("probe: 2 actions for 6 scoops"),
        "{err}"
    );
    let err = terrain_pairs(&sl, &terrain, &actions, &[0; 3]).unwrap_err();
    assert!(
        err.to_string().contains("probe: 3 materials for 6 scoops"),
        "{err}"
    );
}
