//! The `scoop` commands that need no DDS, as a user runs them.

use std::path::PathBuf;
use std::process::Command;

fn scoop() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_scoop"));
    cmd.current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .env("RUST_LOG", "warn");
    cmd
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

#[test]
fn dataset_generate_then_stats_writes_the_report() {
    let data = tmp("data");
    let report = tmp("report");
    run(scoop()
        .args([
            "dataset", "generate", "--splits", "owlat", "--scoops", "4", "--seed", "3", "--out",
        ])
        .arg(&data));
    assert!(data.join("manifest.json").exists() && data.join("owlat.safetensors").exists());
    let md = run(scoop()
        .args(["dataset", "stats", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&report));
    assert!(md.contains("| owlat/all | 4 |"), "{md}");
    for f in ["stats.md", "stats.csv", "volume_histogram.png"] {
        assert!(report.join(f).exists(), "{f} missing");
    }
    let png = std::fs::read(report.join("volume_histogram.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    std::fs::remove_dir_all(data).unwrap();
    std::fs::remove_dir_all(report).unwrap();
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
