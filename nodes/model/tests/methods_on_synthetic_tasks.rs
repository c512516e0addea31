//! Every training method on small synthetic tasks whose volume depends on
//! what the patch shows plus a hidden per-task offset: the adaptive
//! methods must use a support set from an unseen offset to cut their error,
//! SL must ignore it; checkpoints round-trip and refuse a foreign config.

use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_model::checkpoint::{self, DatasetProvenance, ModelCard, PatchSize, CARD_FORMAT};
use scoop_model::train::{train, TrainSetup};
use scoop_model::{
    Method, ModelConfig, ModelFile, QueryBatch, SampleSource, ScoopSamples, Support, VolumeModel,
};
use tch::{Device, Tensor};

const ROWS: usize = 16;
const COLS: usize = 16;

struct Synthetic {
    rgb: Vec<u8>,
    depth: Vec<f32>,
    actions: Vec<[f32; 5]>,
    volume: Vec<f32>,
    task: Vec<i32>,
    names: Vec<(String, Vec<String>)>,
}

/// `tasks` terrains of `per_task` scoops: brightness drives volume
/// (visible), the task offset shifts it (hidden from the patch).
fn synthetic(tasks: &[(f32, &str)], per_task: usize, seed: u64) -> Synthetic {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = Synthetic {
        rgb: vec![],
        depth: vec![],
        actions: vec![],
        volume: vec![],
        task: vec![],
        names: vec![],
    };
    for (t, (offset, material)) in tasks.iter().enumerate() {
        s.names
            .push((format!("task{t}"), vec![material.to_string()]));
        for _ in 0..per_task {
            let brightness: f32 = rng.random_range(0.1..0.9);
            let depth_m: f32 = rng.random_range(0.03..0.08);
            for _ in 0..ROWS * COLS {
                let v =
                    ((brightness + rng.random_range(-0.05..0.05)) * 255.0).clamp(0.0, 255.0) as u8;
                s.rgb.extend([v, v / 2, 255 - v]);
                s.depth.push(rng.random_range(-0.01..0.01));
            }
            s.actions
                .push([0.4, 0.3, 0.0, depth_m, rng.random_range(0..2) as f32]);
            s.volume.push(
                20.0 + 60.0 * brightness
                    + 300.0 * (depth_m - 0.03)
                    + offset
                    + rng.random_range(-2.0..2.0),
            );
            s.task.push(t as i32);
        }
    }
    s
}

fn samples(s: &Synthetic, config: &ModelConfig) -> ScoopSamples {
    let src = SampleSource {
        rows: ROWS,
        cols: COLS,
        patch_rgb: &s.rgb,
        patch_depth: &s.depth,
        actions: &s.actions,
        volume_cm3: &s.volume,
        task: &s.task,
        tasks: s.names.clone(),
    };
    ScoopSamples::new(&src, config).unwrap()
}

fn small_config() -> ModelFile {
    let mut f = ModelFile::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
    )
    .unwrap();
    f.model.conv_channels = vec![4, 8];
    f.model.feature_dim = 16;
    f.model.mean_hidden = vec![16];
    f.model.kernel_hidden = vec![16];
    f.model.kernel_dim = 4;
    f.model.cnp_hidden = vec![16];
    f.model.cnp_latent = 8;
    f.training.max_mean_epochs = 25;
    f.training.max_meta_epochs = 25;
    f.training.folds = 2;
    f.training.batch_size = 32;
    f
}

/// Training tasks with offsets spread over +-25 cm^3 (so kernels learn
/// that scoops of one task share an offset), on four "materials".
fn training_tasks() -> Vec<(f32, &'static str)> {
    (0..8)
        .map(|i| (-25.0 + 50.0 * i as f32 / 7.0, ["a", "b", "c", "d"][i % 4]))
        .collect()
}

fn mae(model: &dyn VolumeModel, test: &ScoopSamples, shots: usize) -> f64 {
    let (inputs, _) = test.task(0);
    let n = inputs.len();
    let q_idx = Tensor::arange_start(shots as i64, n, (tch::Kind::Int64, Device::Cpu));
    let query = QueryBatch::from_inputs(&inputs.select(&q_idx));
    let s_idx = Tensor::arange(shots as i64, (tch::Kind::Int64, Device::Cpu));
    let support = Support {
        inputs: inputs.select(&s_idx),
        volume_cm3: test.volume_cm3[..shots].to_vec(),
    };
    let pred = model.predict(&query, &support).unwrap();
    let truth = &test.volume_cm3[shots..];
    assert!(pred
        .mean_cm3
        .iter()
        .chain(&pred.variance_cm6)
        .all(|v| v.is_finite()));
    pred.mean_cm3
        .iter()
        .zip(truth)
        .map(|(p, t)| (p - t).abs() as f64)
        .sum::<f64>()
        / truth.len() as f64
}

fn trained(method: Method, file: &ModelFile, data: &ScoopSamples) -> Box<dyn VolumeModel> {
    let pb = ProgressBar::hidden();
    let setup = TrainSetup {
        model: &file.model,
        training: &file.training,
        seed: 7,
        device: Device::Cpu,
        progress: &pb,
        distances: None,
        pretrained_mean: None,
    };
    let out = train(method, data, &setup).unwrap();
    assert!(!out.curve.is_empty());
    if method.is_deep_kernel_gp() && method != Method::Dkmt {
        assert_eq!(
            out.splits.len(),
            file.training.folds,
            "{method}: one split per fold"
        );
    }
    out.model
}

/// An action grid (heads sharing each patch's first-layer product among
/// its actions) predicts what the same rows give as a plain batch.
fn grid_rows_predict_as_the_same_rows_one_by_one(
    model: &dyn VolumeModel,
    test: &ScoopSamples,
    config: &ModelConfig,
) {
    let (inputs, target) = test.task(0);
    let patches = inputs.patches.narrow(0, 0, 3);
    let location = inputs.location.narrow(0, 0, 3);
    let grid = QueryBatch::for_grid(patches, location, &[0.035, 0.07], &[0.0, 1.0], config);
    assert!(grid.grid_actions.is_some());
    let rows = QueryBatch {
        patches: grid.patches.shallow_clone(),
        patch_of: grid.patch_of.shallow_clone(),
        action: grid.action.shallow_clone(),
        location: grid.location.shallow_clone(),
        features: None,
        grid_actions: None,
    };
    let shots = Tensor::arange(5, (tch::Kind::Int64, tch::Device::Cpu));
    let support = Support {
        inputs: inputs.select(&shots),
        volume_cm3: Vec::<f32>::try_from(target.narrow(0, 0, 5) * config.volume_scale).unwrap(),
    };
    let (a, b) = (
        model.predict(&grid, &support).unwrap(),
        model.predict(&rows, &support).unwrap(),
    );
    assert_eq!(a.mean_cm3.len(), 12);
    for (k, (x, y)) in a.mean_cm3.iter().zip(&b.mean_cm3).enumerate() {
        assert!(
            (x - y).abs() <= 1e-3 * (1.0 + y.abs()),
            "{}: row {k} mean {x} vs {y}",
            model.method()
        );
    }
    for (k, (x, y)) in a.variance_cm6.iter().zip(&b.variance_cm6).enumerate() {
        assert!(
            (x - y).abs() <= 1e-3 * (1.0 + y.abs()),
            "{}: row {k} variance {x} vs {y}",
            model.method()
        );
    }
}

#[test]
fn adaptive_methods_use_the_support_set_and_sl_ignores_it() {
    tch::set_num_threads(2);
    let file = small_config();
    let data = samples(&synthetic(&training_tasks(), 40, 1), &file.model);
    // An unseen task far outside the training offsets.
    let test = samples(&synthetic(&[(60.0, "e")], 60, 2), &file.model);
    for method in [
        Method::Sl,
        Method::Kcmd,
        Method::KcmdRandom,
        Method::KcmdManual,
        Method::KcmdOffset,
        Method::KcmdAdapt,
        Method::KcmdSpatial,
        Method::KcmdPlace,
        Method::KcmdPath,
        Method::KcmdLook,
        Method::KcmdPress,
        Method::KcmdJam,
        Method::Dkmt,
        Method::Cnp,
        Method::Imaml,
    ] {
        let model = trained(method, &file, &data);
        let (zero, ten) = (
            mae(model.as_ref(), &test, 0),
            mae(model.as_ref(), &test, 10),
        );
        eprintln!("{method}: MAE 0-shot {zero:.2}, 10-shot {ten:.2}");
        grid_rows_predict_as_the_same_rows_one_by_one(model.as_ref(), &test, &file.model);
        if method == Method::Sl {
            // Predictions of the shared query rows do not depend on support.
            assert!((mae(model.as_ref(), &test, 10) - ten).abs() < 1e-9);
            let (inputs, _) = test.task(0);
            let q = QueryBatch::from_inputs(&inputs);
            let a = model.predict(&q, &Support::empty(&inputs)).unwrap();
            let b = model
                .predict(
                    &q,
                    &Support {
                        inputs: inputs.shallow_clone(),
                        volume_cm3: test.volume_cm3.clone(),
                    },
                )
                .unwrap();
            assert_eq!(a, b);
        } else {
            // iMAML's inner loop is 10 clipped steps pulled back towards theta
            // (lambda/2 |phi - theta|^2): it closes only part of a gap this large.
            let ratio = if method == Method::Imaml { 0.85 } else { 0.7 };
            assert!(
                ten < ratio * zero,
                "{method}: 10-shot MAE {ten:.2} should be below {ratio} x 0-shot {zero:.2}"
            );
        }
    }
}

#[test]
fn checkpoints_round_trip_and_refuse_other_configs() {
    tch::set_num_threads(2);
    let file = small_config();
    let mut quick = file.clone();
    quick.training.max_mean_epochs = 2;
    quick.training.max_meta_epochs = 2;
    let data = samples(&synthetic(&training_tasks(), 20, 3), &file.model);
    let test = samples(&synthetic(&[(10.0, "e")], 30, 4), &file.model);
    let dir = std::env::temp_dir().join(format!("scoop_ckpt_{}", std::process::id()));
    for method in [
        Method::Kcmd,
        Method::KcmdOffset,
        Method::KcmdSpatial,
        Method::KcmdPlace,
        Method::KcmdPath,
        Method::KcmdLook,
        Method::KcmdPress,
        Method::Sl,
        Method::Cnp,
        Method::Imaml,
    ] {
        let model = trained(method, &quick, &data);
        let card = ModelCard::new(
            method,
            &file.model,
            &quick.training,
            PatchSize {
                rows: ROWS as i64,
                cols: COLS as i64,
            },
            7,
            DatasetProvenance {
                path: "synthetic".into(),
                config_hash: "0".into(),
                seed: 3,
                scoops: data.len(),
                tasks: 8,
            },
        );
        let d = dir.join(method.name());
        checkpoint::save(&d, model.as_ref(), &card).unwrap();
        let (loaded, loaded_card) = checkpoint::load(&d, Some(&file.model), Device::Cpu).unwrap();
        assert_eq!(loaded_card, card);
        assert_eq!(
            mae(loaded.as_ref(), &test, 5),
            mae(model.as_ref(), &test, 5),
            "{method}: same predictions after reload"
        );
        // Another architecture: refused, naming the field.
        let mut other = file.model.clone();
        other.kernel_dim = 5;
        let err = checkpoint::load(&d, Some(&other), Device::Cpu)
            .err()
            .expect("refused")
            .to_string();
        assert!(
            err.contains("model.kernel_dim") && err.contains('4') && err.contains('5'),
            "{err}"
        );
    }
    // A card whose config does not fit its weights: the tensor is named.
    let d = dir.join("kcmd");
    let text = std::fs::read_to_string(d.join("model.json"))
        .unwrap()
        .replace("\"kernel_dim\": 4", "\"kernel_dim\": 6");
    std::fs::write(d.join("model.json"), text).unwrap();
    let err = checkpoint::load(&d, None, Device::Cpu)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("tensor `kernel.head.fc1.bias`"), "{err}");
    // Not a model card at all.
    let text = std::fs::read_to_string(d.join("model.json"))
        .unwrap()
        .replace(CARD_FORMAT, "something-else");
    std::fs::write(d.join("model.json"), text).unwrap();
    let err = checkpoint::load(&d, None, Device::Cpu)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("something-else") && err.contains(CARD_FORMAT),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
