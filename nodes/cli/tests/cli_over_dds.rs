//! The `scoop` binary as a user runs it: two processes over DDS in a private
//! network namespace, and a clean exit on SIGINT / SIGTERM.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use scoop_system_tests as support;

fn scoop() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_scoop"));
    cmd.current_dir(support::repo_root())
        .env("RUST_LOG", "info,rustdds=error,ros2_client=warn")
        .env("ROS_DISTRO", "jazzy");
    cmd
}

fn spawn_grid_publisher(domain: &str) -> std::process::Child {
    scoop()
        .args(["publish-grid"])
        .env("ROS_DOMAIN_ID", domain)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start publisher")
}

/// Sends `signal` to a child we started and waits for it, with a bound.
fn stop(child: &mut std::process::Child, signal: &str) -> std::process::ExitStatus {
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "scoop did not exit within 10 s of {signal}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn echo_receives_the_published_grid_and_publisher_stops_cleanly() {
    support::require_private_network();
    let mut publisher = spawn_grid_publisher("41");
    let echo = scoop()
        .args([
            "echo",
            "/scoop/action_grid",
            "--type",
            "scoop_msgs/msg/ActionGrid",
            "--qos",
            "latched",
            "--count",
            "1",
            "--timeout",
            "30",
        ])
        .env("ROS_DOMAIN_ID", "41")
        .output()
        .expect("run echo");
    let echo_stderr = String::from_utf8_lossy(&echo.stderr);
    assert!(echo.status.success(), "echo failed: {echo_stderr}");
    let line = String::from_utf8(echo.stdout).unwrap();
    let grid: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(grid["frame_id"], "tray");
    assert_eq!(grid["x"].as_array().map(Vec::len), Some(15));
    assert_eq!(grid["linear_stiffness"], serde_json::json!([250.0, 750.0]));
    // Field order as in the .msg file, as ros2 topic echo prints it.
    assert!(line.find("\"frame_id\"") < line.find("\"x\""), "{line}");
    assert!(
        errors(&echo_stderr, None).is_empty(),
        "echo logged errors:\n{echo_stderr}"
    );

    let status = stop(&mut publisher, "-INT");
    let stderr = std::io::read_to_string(publisher.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "publisher exit {status:?}:\n{stderr}");
    assert!(stderr.contains("SIGINT: shutting down"), "{stderr}");
    assert!(
        errors(&stderr, Some("SIGINT: shutting down")).is_empty(),
        "publisher logged errors:\n{stderr}"
    );
}

/// RustDDS logs this discovery race at ERROR when a peer's participant
/// update overtakes its first announcement (seen in CI while the echo's
/// participant came up); it is about discovery, not about our nodes.
const DISCOVERY_RACE: &str = "Participant was updated, but DB does not have it";

/// The ERROR lines a clean run must not log: every one, except RustDDS's
/// discovery race before `shutdown` (the node's shutdown line; with None,
/// the race is allowed anywhere). Once shutting down, nothing may fail.
fn errors<'a>(stderr: &'a str, shutdown: Option<&str>) -> Vec<&'a str> {
    let mut shutting_down = false;
    stderr
        .lines()
        .filter(|line| {
            shutting_down |= shutdown.is_some_and(|s| line.contains(s));
            line.contains("ERROR") && (shutting_down || !line.contains(DISCOVERY_RACE))
        })
        .collect()
}

#[test]
fn only_the_discovery_race_before_shutdown_is_allowed() {
    let race = "[t ERROR rustdds::rtps::dp_event_loop] Participant was updated, but DB does not have it. Strange.";
    let ours = "[t ERROR scoop_ros::runner] could not publish";
    let stop = "[t INFO  scoop_ros::shutdown] SIGINT: shutting down";
    let before = format!("{race}\n{stop}\n");
    assert!(errors(&before, Some("SIGINT: shutting down")).is_empty());
    let after = format!("{stop}\n{race}\n");
    assert_eq!(errors(&after, Some("SIGINT: shutting down")), vec![race]);
    assert_eq!(
        errors(&format!("{ours}\n{stop}"), Some("SIGINT")),
        vec![ours]
    );
    assert!(errors(race, None).is_empty());
    assert_eq!(errors(ours, None), vec![ours]);
}

#[test]
fn sigterm_also_stops_a_node_cleanly() {
    support::require_private_network();
    let mut publisher = spawn_grid_publisher("42");
    std::thread::sleep(Duration::from_secs(2));
    let status = stop(&mut publisher, "-TERM");
    let stderr = std::io::read_to_string(publisher.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "exit {status:?}:\n{stderr}");
    assert!(
        stderr.contains("SIGTERM: shutting down")
            && errors(&stderr, Some("SIGTERM: shutting down")).is_empty(),
        "{stderr}"
    );
}

#[test]
fn bad_config_names_file_field_and_value() {
    let dir = std::env::temp_dir().join(format!("scoop_cli_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(support::repo_root().join("config/scoop.yaml")).unwrap();
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, text.replace("linear: 750.0", "linear: -750.0")).unwrap();
    let out = scoop()
        .args(["config", "--params"])
        .arg(&bad)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("bad.yaml")
            && stderr.contains("scoop.stiffness.levels.hard.linear")
            && stderr.contains("-750"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
