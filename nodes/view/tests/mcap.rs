//! The view's MCAP files, read back with the mcap crate: one per episode,
//! with every channel the view declares, its schema, and what was shown.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use scoop_core::{Action, CameraIntrinsics, RgbdFrame, ScoopRecord, ScoopStatus, Stiffness};
use scoop_perception::TrayHeightmap;
use scoop_planner::score_map::ScoreMap;
use scoop_view::{channels, EpisodeView, ViewConfig, ViewSinks};

fn config(queue: usize) -> ViewConfig {
    ViewConfig {
        host: "127.0.0.1".into(),
        port: 0,
        tip_hz: 10.0,
        queue,
    }
}

fn frame() -> RgbdFrame {
    let (w, h) = (8u32, 6u32);
    RgbdFrame {
        intrinsics: CameraIntrinsics {
            width: w,
            height: h,
            fx: 5.0,
            fy: 5.0,
            cx: 3.5,
            cy: 2.5,
        },
        rgb: (0..w * h * 3).map(|v| v as u8).collect(),
        depth: vec![0.8; (w * h) as usize],
    }
}

fn map() -> TrayHeightmap {
    TrayHeightmap {
        origin: [0.0, 0.0],
        nx: 9,
        ny: 6,
        cell: 0.1,
        height: vec![0.05; 54],
        rgb: vec![[120, 100, 80]; 54],
    }
}

fn record(attempt: u32) -> ScoopRecord {
    ScoopRecord {
        episode_id: "e".into(),
        attempt,
        observation_id: attempt as u64,
        action: Action::with_paper_gains(0.4, 0.3, 0.0, 0.05, Stiffness::Soft),
        predicted_mean_cm3: 50.0,
        predicted_std_cm3: 10.0,
        volume_cm3: 42.0,
        status: ScoopStatus::Succeeded,
        reason: String::new(),
    }
}

/// Messages per topic and the schema names of an MCAP file.
fn read(path: &std::path::Path) -> (BTreeMap<String, usize>, BTreeMap<String, String>) {
    let bytes = std::fs::read(path).unwrap();
    let mut counts = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        schemas.insert(m.channel.topic.clone(), schema);
    }
    (counts, schemas)
}

#[test]
fn each_episode_gets_a_file_with_every_channel() {
    let dir = std::env::temp_dir().join(format!("scoop_view_mcap_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sinks = ViewSinks {
        serve: false,
        mcap_dir: Some(dir.clone()),
    };
    let view = EpisodeView::start_blocking(&config(64), &sinks, [0.9, 0.6, 0.2]).unwrap();
    assert_eq!(view.port(), None, "no server when not asked");
    let s = 1_000_000_000u64;
    for (e, id) in ["first", "second/one"].iter().enumerate() {
        let t0 = (e as u64 + 1) * 100 * s;
        view.episode(t0, id, 80.0);
        view.observation(t0, frame(), Some(Isometry3::translation(0.45, 0.3, 1.0)));
        view.tray_map(t0, map());
        view.chosen(
            t0,
            record(1).action,
            vec![[0.4, 0.3, 0.05], [0.45, 0.3, 0.0]],
        );
        // 10 Hz of tip poses pass: 1 s of 100 Hz poses is 10.
        for k in 0..100 {
            view.tip(t0 + k * s / 100, Isometry3::translation(0.4, 0.3, 0.1));
        }
        view.score_map(
            t0,
            ScoreMap {
                width: 2,
                height: 1,
                rgb: vec![0; 6],
            },
        );
        view.result(t0 + 2 * s, record(1));
        view.transforms(
            t0,
            vec![("world".into(), "tray".into(), Isometry3::identity())],
        );
    }
    view.close(std::time::Duration::ZERO);
    for id in ["first", "second_one"] {
        let (counts, schemas) = read(&dir.join(id).join("view.mcap"));
        for (topic, schema) in channels::ALL {
            assert_eq!(
                schemas.get(topic).map(String::as_str),
                Some(schema),
                "{id}: {topic}"
            );
        }
        assert_eq!(counts[channels::TIP_POSE], 10, "{id}: {counts:?}");
        assert_eq!(counts[channels::ATTEMPTS], 1, "{id}");
        // The tray outline at the start and with the map, the chosen scoop.
        assert_eq!(counts[channels::SCENE], 3, "{id}");
        // The camera's pose, ten tip transforms, the static one.
        assert_eq!(counts[channels::TF], 12, "{id}");
        // The episode's line and the result's.
        assert_eq!(counts[channels::LOG], 2, "{id}");
    }
}

#[test]
fn a_view_that_falls_behind_drops_instead_of_waiting() {
    let view =
        EpisodeView::start_blocking(&config(1), &ViewSinks::default(), [0.9, 0.6, 0.2]).unwrap();
    let big = RgbdFrame {
        intrinsics: CameraIntrinsics {
            width: 640,
            height: 480,
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
        },
        rgb: vec![7; 640 * 480 * 3],
        depth: vec![0.8; 640 * 480],
    };
    let frames: Vec<RgbdFrame> = (0..50).map(|_| big.clone()).collect();
    let start = std::time::Instant::now();
    for (k, f) in frames.into_iter().enumerate() {
        view.observation(k as u64, f, None);
    }
    let spent = start.elapsed();
    assert!(
        view.dropped() > 0,
        "50 frames into a queue of 1 all shown at once?"
    );
    // Handing over a frame moves it: microseconds, whatever the thread does.
    assert!(spent < std::time::Duration::from_millis(50), "{spent:?}");
    view.close(std::time::Duration::ZERO);
}
