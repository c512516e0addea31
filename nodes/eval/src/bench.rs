//! `scoop bench model`: prediction latency for a whole action grid, and
//! the wall time of a full kCMD training, as a Markdown report.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use indicatif::ProgressBar;
use scoop_dataset::Split;
use scoop_model::checkpoint;
use scoop_model::train::{kcmd_task_distances, train, TrainSetup};
use scoop_model::{Method, ModelFile, QueryBatch, Support};
use tch::{Device, Kind, Tensor};

use crate::load::load_split;
use crate::training::device_name;
use crate::EvalError;

/// The paper's grid: 15 x 12 positions x 8 yaws = 1,440 patches, times
/// 4 depths x 2 stiffness levels = 11,520 actions.
pub const GRID_PATCHES: i64 = 1440;
pub const GRID_DEPTHS: [f32; 4] = [0.03, 0.046_666_7, 0.063_333_3, 0.08];

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

pub fn run(
    data: &Path,
    model_dir: &Path,
    config: &ModelFile,
    device: Device,
    train_kcmd: bool,
) -> Result<String, EvalError> {
    let mut md = format!(
        "# Model benchmark\n\nDevice: {}, libtorch threads: {}.\n\n",
        device_name(device),
        tch::get_num_threads()
    );
    let (model, card) = checkpoint::load(model_dir, Some(&config.model), device)?;
    let test = load_split(data, Split::Test, &config.model)?;
    let n = test.samples.len() as i64;
    if n < GRID_PATCHES {
        return Err(EvalError::Data(format!(
            "test split has {n} scoops; the benchmark needs {GRID_PATCHES} patches"
        )));
    }
    // Real patches from the test split stand in for one observation's 1,440
    // grid patches (the crop itself is benchmarked by `scoop bench sim`).
    let patches = test
        .samples
        .inputs
        .patches
        .narrow(0, 0, GRID_PATCHES)
        .to_device(device);
    let location = test.samples.inputs.location.narrow(0, 0, GRID_PATCHES);
    let query = QueryBatch::for_grid(patches, location, &GRID_DEPTHS, &[0.0, 1.0], &config.model);
    let (inputs, _) = test.samples.task(1);
    let idx = Tensor::arange(10, (Kind::Int64, Device::Cpu));
    let support = Support {
        inputs: inputs.select(&idx).to_device(device),
        volume_cm3: test.samples.tasks[1].samples[..10]
            .iter()
            .map(|&i| test.samples.volume_cm3[i as usize])
            .collect(),
    };
    let mut times = Vec::new();
    for rep in 0..23 {
        let t = Instant::now();
        let pred = model.predict(&query, &support)?;
        if device != Device::Cpu {
            tch::Cuda::synchronize(0);
        }
        let dt = t.elapsed().as_secs_f64() * 1e3;
        if pred.mean_cm3.len() != 11_520 {
            return Err(EvalError::Data(format!(
                "predicted {} actions, expected 11520",
                pred.mean_cm3.len()
            )));
        }
        if rep >= 3 {
            times.push(dt);
        }
    }
    times.sort_by(f64::total_cmp);
    let _ = writeln!(
        md,
        "## Predict every action of one observation\n\n{} model ({}), 11,520 actions = 1,440 patches x 4 depths x 2 stiffness levels, 10-shot support set; 20 timed runs after 3 warm-up runs. Target: <= 150 ms on the 2-core CPU.\n\n| median | min | p90 | max |\n|---|---|---|---|\n| {:.1} ms | {:.1} ms | {:.1} ms | {:.1} ms |\n",
        card.method,
        model_dir.display(),
        percentile(&times, 0.5),
        times[0],
        percentile(&times, 0.9),
        times[times.len() - 1]
    );
    if train_kcmd {
        let train_split = load_split(data, Split::Train, &config.model)?;
        let pb = ProgressBar::hidden();
        let t = Instant::now();
        let distances = kcmd_task_distances(
            &train_split.samples,
            config.model.depth_scale,
            &Default::default(),
        )?;
        let t_dist = t.elapsed().as_secs_f64();
        let setup = TrainSetup {
            model: &config.model,
            training: &config.training,
            seed: 0,
            device,
            progress: &pb,
            distances: Some(&distances),
            pretrained_mean: None,
        };
        let out = train(Method::Kcmd, &train_split.samples, &setup)?;
        let total = t.elapsed().as_secs_f64();
        let epochs = |prefix: &str| {
            out.curve
                .iter()
                .filter(|c| c.stage.starts_with(prefix))
                .count()
        };
        let _ = writeln!(
            md,
            "## Full kCMD training (K = {}) from scratch\n\n{} training tasks, {} scoops, seed 0. Target: <= 30 minutes on the 2-core CPU.\n\n| stage | |\n|---|---|\n| Sinkhorn divergences ({} task pairs) | {:.1} s |\n| theta_f, theta_m + {} fold means + kernel | {:.1} s |\n| total | {:.1} s ({:.1} min) |\n| epochs: mean / fold means / kernel | {} / {} / {} |\n",
            config.training.folds,
            train_split.samples.tasks.len(),
            train_split.samples.len(),
            distances.len() * (distances.len() - 1) / 2,
            t_dist,
            config.training.folds,
            total - t_dist,
            total,
            total / 60.0,
            epochs("mean"),
            epochs("fold"),
            epochs("kernel"),
        );
    }
    Ok(md)
}
