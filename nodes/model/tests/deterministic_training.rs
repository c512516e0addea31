//! The same seed gives the same model, and iMAML's outer rate is the one
//! configured (its own test binary, one test: tch's RNG is process-global,
//! so a test training in parallel would interleave draws).

use indicatif::ProgressBar;
use scoop_model::train::{train, TrainSetup};
use scoop_model::{Method, ModelFile, SampleSource, ScoopSamples};
use tch::Device;

fn weights(
    method: Method,
    seed: u64,
    data: &ScoopSamples,
    file: &ModelFile,
) -> Vec<(String, Vec<f32>)> {
    let pb = ProgressBar::hidden();
    let setup = TrainSetup {
        model: &file.model,
        training: &file.training,
        seed,
        device: Device::Cpu,
        progress: &pb,
        distances: None,
        pretrained_mean: None,
    };
    let out = train(method, data, &setup).unwrap();
    let mut v: Vec<(String, Vec<f32>)> = out
        .model
        .var_store()
        .variables()
        .into_iter()
        .map(|(k, t)| (k, Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

#[test]
fn same_seed_same_weights_other_seed_other_weights() {
    let mut file = ModelFile::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
    )
    .unwrap();
    file.model.conv_channels = vec![4];
    file.model.feature_dim = 8;
    file.model.mean_hidden = vec![8];
    file.model.kernel_hidden = vec![8];
    file.model.kernel_dim = 4;
    file.training.max_mean_epochs = 3;
    file.training.max_meta_epochs = 3;
    file.training.folds = 2;
    let (rows, cols, per_task, tasks) = (8usize, 8usize, 12usize, 4usize);
    let n = per_task * tasks;
    let rgb: Vec<u8> = (0..n * rows * cols * 3)
        .map(|i| (i * 37 % 251) as u8)
        .collect();
    let depth: Vec<f32> = (0..n * rows * cols)
        .map(|i| ((i * 13 % 17) as f32 - 8.0) * 1e-3)
        .collect();
    let actions: Vec<[f32; 5]> = (0..n)
        .map(|i| [0.4, 0.3, 0.0, 0.03 + 0.01 * (i % 5) as f32, (i % 2) as f32])
        .collect();
    let volume: Vec<f32> = (0..n).map(|i| (i * 7 % 60) as f32).collect();
    let task: Vec<i32> = (0..n).map(|i| (i / per_task) as i32).collect();
    let src = SampleSource {
        rows,
        cols,
        patch_rgb: &rgb,
        patch_depth: &depth,
        actions: &actions,
        volume_cm3: &volume,
        task: &task,
        tasks: (0..tasks)
            .map(|t| (format!("t{t}"), vec![["a", "b"][t % 2].to_string()]))
            .collect(),
    };
    let data = ScoopSamples::new(&src, &file.model).unwrap();
    for method in [Method::Sl, Method::KcmdRandom, Method::Cnp] {
        let a = weights(method, 5, &data, &file);
        assert_eq!(
            a,
            weights(method, 5, &data, &file),
            "{method}: same seed, different weights"
        );
        assert_ne!(
            a,
            weights(method, 6, &data, &file),
            "{method}: the seed has no effect"
        );
    }
    // iMAML's outer Adam takes `imaml_meta_lr` where it is set, `mean_lr`
    // where not (here, not in a test of its own, for the RNG's sake).
    let with_meta_lr = |lr: Option<f64>| {
        let mut f = file.clone();
        f.training.imaml_meta_lr = lr;
        weights(Method::Imaml, 5, &data, &f)
    };
    let default = with_meta_lr(None);
    assert_eq!(
        default,
        with_meta_lr(Some(file.training.mean_lr)),
        "imaml: an absent outer rate is not mean_lr"
    );
    assert_ne!(
        default,
        with_meta_lr(Some(file.training.mean_lr / 5.0)),
        "imaml: imaml_meta_lr has no effect"
    );
}
