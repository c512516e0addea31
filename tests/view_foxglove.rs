//! The Foxglove view of an episode, checked the way Foxglove reads it: a
//! client speaking the Foxglove WebSocket protocol (tests/peers/
//! foxglove_peer.py) subscribes to every channel the view advertises
//! during a short in-process episode and decodes what comes with the
//! advertised protobuf schemas; the episode's MCAP file reads back with
//! Foxglove's mcap package with the same channels and messages.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use scoop_system_tests as support;
use support::view::{check_view, expected_channels, topics_and_schemas};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foxglove_client_sees_every_channel_of_an_in_process_episode() {
    let dir = std::env::temp_dir().join(format!("scoop_view_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mcap_dir = dir.join("view");
    let mut scoop = Command::new(support::workspace_bin("scoop"))
        .current_dir(support::repo_root())
        .args([
            "bench",
            "loop",
            "--terrains",
            "1",
            "--attempts",
            "2",
            "--out",
            dir.join("bench.md").to_str().unwrap(),
            "--view",
            "--view-port",
            "0",
            "--view-wait",
            "120",
            "--view-mcap",
            mcap_dir.to_str().unwrap(),
        ])
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let (lines, from_scoop) = std::sync::mpsc::channel();
    let stdout = scoop.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if lines.send(line).is_err() {
                break;
            }
        }
    });
    let scoop = support::ChildGuard(scoop);
    let url = loop {
        let line = from_scoop
            .recv_timeout(Duration::from_secs(120))
            .expect("scoop bench loop names its view's address");
        if let Some(url) = line.strip_prefix("view: ") {
            break url.to_string();
        }
    };
    let mut client = support::peer::foxglove_peer(&["listen", "--url", &url, "--seconds", "300"]);
    let advertised = client.expect("advertised").await;
    assert_eq!(
        topics_and_schemas(&advertised["advertised"]),
        expected_channels()
    );
    // The episode runs once everything is subscribed; the client reads
    // until the server closes at the end.
    let live = tokio::time::timeout(Duration::from_secs(300), client.expect("received"))
        .await
        .expect("the view's server closes after the episode");
    check_view(&live, 2);
    let status = scoop.wait();
    assert!(status.success(), "scoop bench loop: {status}");
    let report = std::fs::read_to_string(dir.join("bench.md")).unwrap();
    assert!(
        report.contains("Foxglove view: on (0 updates dropped)"),
        "{report}"
    );

    // The episode's file: the same channels, every message sent live.
    let file = mcap_dir.join("bench-sand-1").join("view.mcap");
    let recorded = support::peer::foxglove_mcap(&file);
    assert_eq!(
        topics_and_schemas(&recorded["channels"]),
        expected_channels()
    );
    assert_eq!(recorded["received"], live["received"], "MCAP against live");
    check_view(&recorded, 2);
}
