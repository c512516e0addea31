//! The `scoop` commands that need no DDS, as a user runs them.

use std::path::PathBuf;
use std::process::Command;

fn scoop() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_scoop"));
    cmd.current_dir(support_root()).env("RUST_LOG", "warn");
    cmd
}

fn support_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("scoop_cli_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().expect("scoop runs");
    assert!(
        out.status.success(),
        "{:?} failed:\n{}",
        cmd,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `scoop dataset generate` of a few scoops per terrain into `out`.
fn generate(splits: &str, scoops: &str, seed: &str, out: &std::path::Path) {
    run(scoop()
        .args([
            "dataset", "generate", "--splits", splits, "--scoops", scoops, "--seed", seed,
        ])
        .arg("--out")
        .arg(out));
}

/// `scoop train` of `method` seed 0 on `data` with `config` into `out`.
fn train_command(
    method: &str,
    data: &std::path::Path,
    config: &std::path::Path,
    out: &std::path::Path,
) -> Command {
    let mut cmd = scoop();
    cmd.args(["train", "--method", method, "--seed", "0", "--data"])
        .arg(data)
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out);
    cmd
}

/// `scoop train` of SL seed 0 on `data` with `config` into `out`.
fn train_sl(data: &std::path::Path, config: &std::path::Path, out: &std::path::Path) {
    run(&mut train_command("sl", data, config, out));
}

/// model.yaml in `work` with a short training: two mean epochs are
/// enough to have a checkpoint.
fn short_training_config(work: &std::path::Path) -> PathBuf {
    std::fs::create_dir_all(work).unwrap();
    let config = work.join("model.yaml");
    let text = std::fs::read_to_string(support_root().join("config/model.yaml")).unwrap();
    assert!(text.contains("max_mean_epochs: 40"));
    std::fs::write(
        &config,
        text.replace("max_mean_epochs: 40", "max_mean_epochs: 2"),
    )
    .unwrap();
    config
}

#[test]
fn dataset_generate_then_stats_writes_the_report() {
    let data = tmp("data");
    let report = tmp("report");
    generate("owlat", "4", "3", &data);
    assert!(data.join("manifest.json").exists() && data.join("owlat.safetensors").exists());
    // The paper's protocol is the default: the WAM plans OWLAT's scoops.
    assert_eq!(planned_by(&data).as_deref(), Some("owlat_wam"));
    let md = run(scoop()
        .args(["dataset", "stats", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&report));
    assert!(md.contains("| owlat/all | 4 |"), "{md}");
    // Every scoop lands in one cell of the swept-ground table.
    let swept = std::fs::read_to_string(report.join("swept_ground.csv")).unwrap();
    let scoops: usize = swept
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(4).unwrap().parse::<usize>().unwrap())
        .sum();
    assert_eq!(scoops, 4, "{swept}");
    assert!(
        md.contains("## Jams and volume by the ground the blade sweeps"),
        "{md}"
    );
    for f in [
        "stats.md",
        "stats.csv",
        "swept_ground.csv",
        "volume_histogram.png",
    ] {
        assert!(report.join(f).exists(), "{f} missing");
    }
    let png = std::fs::read(report.join("volume_histogram.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    std::fs::remove_dir_all(data).unwrap();
    std::fs::remove_dir_all(report).unwrap();
}

/// The platform that planned `data`'s OWLAT split, from its manifest.
fn planned_by(data: &std::path::Path) -> Option<String> {
    let text = std::fs::read_to_string(data.join("manifest.json")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    manifest["splits"]["owlat"]["planned_by"]["platform"]
        .as_str()
        .map(str::to_owned)
}

#[test]
fn every_draw_collection_keeps_scoops_no_arm_planned() {
    let data = tmp("every_draw");
    run(scoop()
        .args(["dataset", "generate", "--splits", "owlat", "--scoops", "3"])
        .args(["--collection", "every-draw", "--out"])
        .arg(&data));
    assert_eq!(planned_by(&data), None);
    std::fs::remove_dir_all(data).unwrap();
    let both = scoop()
        .args([
            "dataset",
            "generate",
            "--planned",
            "--collection",
            "every-draw",
        ])
        .output()
        .unwrap();
    assert!(!both.status.success());
    let err = String::from_utf8_lossy(&both.stderr);
    assert!(err.contains("--collection"), "{err}");
}

#[test]
fn unknown_split_is_named() {
    let out = scoop()
        .args(["dataset", "generate", "--splits", "moon", "--out"])
        .arg(tmp("x"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown split \"moon\""));
}

#[test]
fn gallery_writes_colour_and_depth_before_and_after() {
    let out = tmp("gallery");
    run(scoop().args(["sim", "gallery", "--out"]).arg(&out));
    let files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files.len(), 28, "{files:?}");
    for comp in [
        "single",
        "mixture",
        "partition",
        "layers",
        "rock_field",
        "cardboard_sheet",
        "owlat",
    ] {
        for tag in ["before_rgb", "before_depth", "after_rgb", "after_depth"] {
            assert!(
                files.iter().any(|f| f.starts_with(comp) && f.contains(tag)),
                "{comp} {tag}"
            );
        }
    }
    std::fs::remove_dir_all(out).unwrap();
}

/// `scoop eval --test-data X` evaluates trained checkpoints on X's test
/// split without retraining: the same report as when X is the dataset,
/// another than on the training dataset's own test split.
#[test]
fn eval_takes_the_test_split_of_another_dataset() {
    let (train, other, models, work) = (
        tmp("eval_train"),
        tmp("eval_other"),
        tmp("eval_models"),
        tmp("eval_work"),
    );
    let config = short_training_config(&work);
    for (dir, splits, seed) in [(&train, "train,test", "3"), (&other, "test", "4")] {
        generate(splits, "6", seed, dir);
    }
    train_sl(&train, &config, &models.join("sl-seed0"));
    let eval = |data: &PathBuf, test_data: Option<&PathBuf>, out: &str| {
        let mut cmd = scoop();
        cmd.args([
            "eval",
            "deployment",
            "--methods",
            "sl",
            "--seeds",
            "0",
            "--data",
        ])
        .arg(data)
        .arg("--models")
        .arg(&models)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(work.join(out));
        if let Some(t) = test_data {
            cmd.arg("--test-data").arg(t);
        }
        run(&mut cmd);
        std::fs::read_to_string(work.join(out).join("deployment.csv")).unwrap()
    };
    let elsewhere = eval(&train, Some(&other), "elsewhere");
    assert_eq!(
        elsewhere,
        eval(&other, None, "as_data"),
        "--test-data X reads X's test split"
    );
    assert_ne!(
        elsewhere,
        eval(&train, None, "own"),
        "the training dataset's own test split differs"
    );
    let md = std::fs::read_to_string(work.join("elsewhere/deployment.md")).unwrap();
    assert!(
        md.contains(other.to_str().unwrap()) && md.contains("6 dataset scoops"),
        "{md}"
    );
    assert!(!md.contains("stopped-ground rule"), "{md}");
    // The loop's stopped-ground rule replayed, and stated; a bad value named.
    let rule = |value: &str| {
        scoop()
            .args(["eval", "deployment", "--methods", "sl", "--seeds", "0"])
            .args(["--stopped-ground", value, "--data"])
            .arg(&train)
            .arg("--models")
            .arg(&models)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(work.join("rule"))
            .output()
            .expect("scoop runs")
    };
    let out = rule("avoid");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(work.join("rule/deployment.md")).unwrap();
    assert!(md.contains("the closed loop's stopped-ground rule"), "{md}");
    let out = rule("maybe");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--stopped-ground \"maybe\": avoid or keep"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for d in [train, other, models, work] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// `scoop` caps libtorch's CPU kernels at AVX2 itself (scoop_model::cpu),
/// so a seed trains the same bytes as with the caps set by hand, whatever
/// the CPU; `ONEDNN_MAX_CPU_ISA=ALL` lifts the cap. (On an AVX2 CPU the
/// two agree anyway; on this project's AVX-512 machine they do only
/// through the cap: the convolutions' kernels sum in another order.)
#[test]
fn training_writes_the_same_weights_with_the_cpu_kernels_capped_by_hand() {
    let (data, work) = (tmp("cap_data"), tmp("cap_work"));
    let config = short_training_config(&work);
    generate("train", "6", "3", &data);
    let caps = scoop_model::cpu::INSTRUCTION_SET_CAPS;
    let train = |name: &str, env: &[(&str, &str)]| {
        let out = work.join(name);
        let mut cmd = train_command("sl", &data, &config, &out);
        for (c, _) in caps {
            cmd.env_remove(c);
        }
        run(cmd.envs(env.iter().copied()));
        std::fs::read(out.join("weights.safetensors")).unwrap()
    };
    let own = train("own", &[]);
    let by_hand = train("by_hand", &caps);
    assert!(own == by_hand, "the binary's own cap trains other weights");
    let uncapped = train("uncapped", &[("ONEDNN_MAX_CPU_ISA", "ALL")]);
    eprintln!(
        "uncapped oneDNN kernels train {} weights on this CPU",
        if uncapped == own { "the same" } else { "other" }
    );
    for d in [data, work] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// `scoop eval residuals --split owlat` pairs the WAM's OWLAT scoops with
/// the checkpoints trained on the UIUC terrains; an unknown split is named
/// with the ones there are.
#[test]
fn residuals_study_the_owlat_split() {
    let (data, models, work) = (tmp("res_data"), tmp("res_models"), tmp("res_work"));
    let config = short_training_config(&work);
    generate("train,owlat", "6", "3", &data);
    train_sl(&data, &config, &models.join("sl-seed0"));
    let residuals = |split: &str| {
        scoop()
            .args([
                "eval",
                "residuals",
                "--split",
                split,
                "--methods",
                "sl",
                "--seeds",
                "0",
            ])
            .arg("--data")
            .arg(&data)
            .arg("--models")
            .arg(&models)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(work.join("residuals"))
            .output()
            .expect("scoop runs")
    };
    let out = residuals("owlat");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(work.join("residuals/residuals.md")).unwrap();
    assert!(md.contains("The owlat split"), "{md}");
    let out = residuals("moon");
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--split \"moon\": train, test or owlat"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for d in [data, models, work] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// A kCMD trained on the seed's SL checkpoint (`scoop train
/// --pretrained-sl`) is the one `scoop eval --train-missing` trains, to the
/// byte, and its card names the SL weights it reused; trained alone, the
/// same seed is another model (the folds draw their splits from another
/// point of the seed's stream). The experiments' checkpoints are made the
/// second way, so reproducing them takes the first.
#[test]
fn kcmd_on_the_sl_checkpoint_is_the_one_train_missing_trains() {
    let (data, models, alone, work) = (
        tmp("reuse_data"),
        tmp("reuse_models"),
        tmp("reuse_alone"),
        tmp("reuse_work"),
    );
    let config = short_training_config(&work);
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.contains("folds: 10") && text.contains("max_meta_epochs: 60"));
    std::fs::write(
        &config,
        text.replace("folds: 10", "folds: 2")
            .replace("max_meta_epochs: 60", "max_meta_epochs: 3"),
    )
    .unwrap();
    generate("train,test", "6", "3", &data);
    let weights = |dir: &PathBuf| std::fs::read(dir.join("weights.safetensors")).unwrap();
    let train = |method: &str, out: PathBuf, pretrained: Option<PathBuf>| {
        let mut cmd = train_command(method, &data, &config, &out);
        if let Some(p) = pretrained {
            cmd.arg("--pretrained-sl").arg(p);
        }
        let output = cmd.output().expect("scoop runs");
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        assert!(output.status.success(), "{cmd:?} failed:\n{stderr}");
        (out, stderr)
    };
    let (sl, _) = train("sl", models.join("sl-seed0"), None);
    let (on_sl, quiet) = train("kcmd", alone.join("on_sl"), Some(sl.clone()));
    let (by_itself, _) = train("kcmd", alone.join("by_itself"), None);
    assert!(!quiet.contains("--pretrained-sl"), "{quiet}");
    // Trained alone beside the seed's SL, as one reproducing a report
    // would: the command says which SL the experiments reuse.
    let (beside, warned) = train("kcmd", models.join("kcmd-alone"), None);
    assert!(
        warned.contains(&format!("--pretrained-sl {}", sl.display())),
        "{warned}"
    );
    assert!(weights(&beside) == weights(&by_itself));
    std::fs::remove_dir_all(beside).unwrap();
    run(scoop()
        .args([
            "eval",
            "deployment",
            "--methods",
            "sl,kcmd",
            "--seeds",
            "0",
            "--train-missing",
            "--data",
        ])
        .arg(&data)
        .arg("--models")
        .arg(&models)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(work.join("deployment")));
    let card = |dir: &PathBuf| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.join("model.json")).unwrap()).unwrap()
    };
    let by_eval = models.join("kcmd-seed0");
    assert!(
        weights(&on_sl) == weights(&by_eval),
        "--pretrained-sl trains another kCMD than --train-missing"
    );
    assert!(
        weights(&on_sl) != weights(&by_itself),
        "trained alone, the seed gave the same kCMD"
    );
    use sha2::Digest;
    let sl_hash = hex::encode(sha2::Sha256::digest(weights(&sl)));
    for dir in [&on_sl, &by_eval] {
        let reused = &card(dir)["pretrained_mean"];
        assert_eq!(reused["weights_sha256"], sl_hash.as_str(), "{reused}");
    }
    assert!(card(&by_itself).get("pretrained_mean").is_none());
    for d in [data, models, alone, work] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
