//! Debiased Sinkhorn divergence against POT's log-domain solver
//! (goldens from scripts/make_sinkhorn_goldens.py).

use scoop_model::transport::{entropic_ot, sinkhorn_divergence, Cloud, SinkhornConfig};
use serde::Deserialize;

#[derive(Deserialize)]
struct Case {
    x: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
    blur: f64,
    ot_xy: f64,
    divergence: f64,
}

#[derive(Deserialize)]
struct Goldens {
    cases: Vec<Case>,
}

fn cloud(rows: &[Vec<f64>]) -> Cloud {
    Cloud {
        dim: rows[0].len(),
        points: rows.iter().flatten().copied().collect(),
    }
}

#[test]
fn divergence_matches_pot_within_1e_3_relative() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/sinkhorn.json"
    ))
    .unwrap();
    let goldens: Goldens = serde_json::from_str(&text).unwrap();
    assert_eq!(goldens.cases.len(), 3);
    for (i, c) in goldens.cases.iter().enumerate() {
        let config = SinkhornConfig {
            blur: c.blur,
            ..SinkhornConfig::default()
        };
        let (x, y) = (cloud(&c.x), cloud(&c.y));
        let t = std::time::Instant::now();
        let ot = entropic_ot(&x, &y, &config);
        let s = sinkhorn_divergence(&x, &y, &config);
        eprintln!(
            "case {i}: OT {ot} (POT {}), S {s} (POT {}), {:?}",
            c.ot_xy,
            c.divergence,
            t.elapsed()
        );
        assert!(
            (ot - c.ot_xy).abs() <= 1e-3 * c.ot_xy.abs(),
            "case {i}: OT_eps ours {ot}, POT {}",
            c.ot_xy
        );
        assert!(
            (s - c.divergence).abs() <= 1e-3 * c.divergence.abs(),
            "case {i}: divergence ours {s}, POT {}",
            c.divergence
        );
    }
}
