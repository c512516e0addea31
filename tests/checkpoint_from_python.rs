//! A checkpoint is usable without this code: Python (json + numpy +
//! safetensors) reads the card, finds every tensor, and recomputes the
//! deep mean from the raw weights to the same predictions.

use std::process::Command;

use scoop_model::checkpoint::{self, DatasetProvenance, ModelCard, PatchSize};
use scoop_model::model::{DeepKernelGp, Method, QueryBatch, Support, VolumeModel};
use scoop_model::ModelFile;
use scoop_system_tests as support;
use tch::{Device, Kind, Tensor};

#[test]
fn python_reads_the_checkpoint_and_reproduces_the_mean() {
    let root = support::repo_root();
    let file = ModelFile::load(&root.join("config/model.yaml")).unwrap();
    tch::manual_seed(11);
    let model = DeepKernelGp::new(Method::Kcmd, &file.model, 32, 32, Device::Cpu);
    let card = ModelCard::new(
        Method::Kcmd,
        &file.model,
        &file.training,
        PatchSize { rows: 32, cols: 32 },
        11,
        DatasetProvenance {
            path: "none".into(),
            config_hash: "0".into(),
            seed: 0,
            scoops: 0,
            tasks: 0,
        },
    );
    let dir = std::env::temp_dir().join(format!("scoop_ckpt_py_{}", std::process::id()));
    checkpoint::save(&dir, &model, &card).unwrap();
    let patches = Tensor::rand([6, 4, 32, 32], (Kind::Float, Device::Cpu)) - 0.5;
    let action = Tensor::rand([6, 2], (Kind::Float, Device::Cpu)) * 2.0 - 1.0;
    let inputs = dir.join("inputs.safetensors");
    Tensor::write_safetensors(&[("patches", &patches), ("action", &action)], &inputs).unwrap();
    let ours = model
        .predict(
            &QueryBatch {
                patches: patches.shallow_clone(),
                patch_of: Tensor::arange(6, (Kind::Int64, Device::Cpu)),
                action: action.shallow_clone(),
                location: Tensor::zeros([6, 2], (Kind::Float, Device::Cpu)),
                features: None,
                grid_actions: None,
            },
            &Support::empty(&scoop_model::ScoopInputs {
                patches: patches.shallow_clone(),
                action: action.shallow_clone(),
                location: Tensor::zeros([6, 2], (Kind::Float, Device::Cpu)),
            }),
        )
        .unwrap();
    let out = Command::new(support::peer_python())
        .arg(support::peer_script("read_checkpoint.py"))
        .arg(&dir)
        .arg(&inputs)
        .output()
        .expect("run read_checkpoint.py");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["method"], "kcmd");
    let names = v["tensors"].as_object().unwrap();
    for name in model.var_store().variables().keys() {
        assert!(names.contains_key(name), "python did not find {name}");
    }
    let theirs: Vec<f64> = v["mean"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(theirs.len(), 6);
    for (a, b) in ours.mean_cm3.iter().zip(&theirs) {
        assert!(
            (*a as f64 - b).abs() <= 1e-3 * b.abs().max(1.0),
            "rust {a} vs numpy {b}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
