//! The committed golden files are exactly what their generator scripts
//! produce from the current interface files, so a .msg edit without
//! regenerated goldens (or a hand-edited golden) fails here.

use std::process::Command;

use scoop_system_tests as support;

/// Numbers may differ in the last bits between BLAS kernels of different
/// CPUs; everything else must be identical.
fn same_json(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_json(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => a == b,
    }
}

fn regenerate_and_compare(script: &str, committed: &str) {
    let root = support::repo_root();
    let out = std::env::temp_dir().join(format!(
        "scoop_golden_{}_{}",
        std::process::id(),
        committed.replace('/', "_")
    ));
    let mut cmd = Command::new(support::peer_python());
    cmd.arg(root.join(script));
    if script.contains("cdr") {
        cmd.arg("--out").arg(&out);
    } else {
        cmd.env("SCOOP_GOLDEN_OUT", &out);
    }
    let status = cmd.output().expect("run generator");
    assert!(
        status.status.success(),
        "{script} failed:\n{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let fresh = std::fs::read(&out).expect("generator wrote its output");
    let kept = std::fs::read(root.join(committed)).expect("committed golden");
    let _ = std::fs::remove_file(&out);
    let fresh: serde_json::Value =
        serde_json::from_slice(&fresh).expect("generator output is JSON");
    let kept: serde_json::Value = serde_json::from_slice(&kept).expect("committed golden is JSON");
    assert!(
        same_json(&fresh, &kept),
        "{committed} is stale: rerun {script}"
    );
}

#[test]
fn cdr_goldens_match_the_interface_files() {
    regenerate_and_compare(
        "msgs/scripts/make_cdr_goldens.py",
        "msgs/tests/golden/cdr_golden.json",
    );
}

#[test]
fn gp_goldens_are_reproducible() {
    regenerate_and_compare(
        "nodes/model/scripts/make_gp_goldens.py",
        "nodes/model/tests/golden/gp_nlml.json",
    );
}
