//! The real ROS 2 Jazzy peer (tests/peers/rclpy_peer.py: rclpy on
//! rmw_fastrtps_cpp, with scoop_msgs colcon-built from msgs/) and the golden
//! sample values both sides build messages from.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use scoop_msgs::RosMessage;
use serde_json::Value;
use tokio::sync::mpsc;

use crate::{repo_root, ChildGuard, DELIVERY_TIMEOUT};

/// The golden samples of msgs/tests/golden/cdr_golden.json, by ROS type
/// name (`pkg/msg/Name`, `pkg/srv/Name_Request`, ...), two per type.
pub fn golden_values() -> BTreeMap<String, Vec<Value>> {
    let path = repo_root().join("msgs/tests/golden/cdr_golden.json");
    let text = std::fs::read_to_string(&path).expect("golden file is part of the repo");
    let doc: Value = serde_json::from_str(&text).expect("golden file is JSON");
    let mut out: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for case in doc["cases"].as_array().expect("cases array") {
        out.entry(case["type"].as_str().expect("type").to_string())
            .or_default()
            .push(case["value"].clone());
    }
    out
}

/// The golden samples of `T`: the JSON the peer builds its message from,
/// and the value our side builds.
pub fn goldens_of<T: RosMessage + serde::de::DeserializeOwned>() -> Vec<(Value, T)> {
    let name = T::ros_type_name();
    golden_values()
        .remove(&name)
        .unwrap_or_else(|| panic!("no golden samples of {name}"))
        .into_iter()
        .map(|v| {
            let typed = serde_json::from_value(v.clone())
                .unwrap_or_else(|e| panic!("golden {name} does not fit the Rust type: {e}"));
            (v, typed)
        })
        .collect()
}

/// A JSON value the peer printed, read as `T`.
pub fn decode<T: serde::de::DeserializeOwned>(value: &Value) -> T {
    serde_json::from_value(value.clone())
        .unwrap_or_else(|e| panic!("the peer's {value} does not decode: {e}"))
}

/// A running `rclpy_peer.py` command: its stdout as JSON lines. Stopped
/// (SIGTERM, then SIGKILL) when dropped.
pub struct RclpyPeer {
    lines: mpsc::UnboundedReceiver<Value>,
    seen: Vec<Value>,
    _process: ChildGuard,
}

impl RclpyPeer {
    /// Starts `rclpy_peer.py <args>` in ROS domain `domain` through
    /// scripts/jazzy-run. The caller checks the private network first.
    pub fn spawn(domain: u16, args: &[&str]) -> Self {
        let mut child = Command::new(repo_root().join("scripts/jazzy-run"))
            .arg("python3")
            .arg(repo_root().join("tests/peers/rclpy_peer.py"))
            .args(args)
            .current_dir(repo_root())
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
            .env_remove("ROS_LOCALHOST_ONLY")
            .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the rclpy peer (scripts/jazzy-run)");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = mpsc::unbounded_channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                // A line that is not JSON still reaches the test, for its message.
                let value = serde_json::from_str(&line).unwrap_or(Value::String(line));
                if tx.send(value).is_err() {
                    break;
                }
            }
        });
        Self {
            lines,
            seen: Vec::new(),
            _process: ChildGuard(child),
        }
    }

    /// The next line within `timeout`; None when none came or the peer ended.
    pub async fn next_within(&mut self, timeout: Duration) -> Option<Value> {
        let line = tokio::time::timeout(timeout, self.lines.recv())
            .await
            .ok()
            .flatten()?;
        self.seen.push(line.clone());
        Some(line)
    }

    /// The first line with a field `key`, within [`DELIVERY_TIMEOUT`]; panics
    /// with every line seen when none comes (or the peer reports an error).
    pub async fn expect(&mut self, key: &str) -> Value {
        let deadline = tokio::time::Instant::now() + DELIVERY_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            match self.next_within(left).await {
                Some(line) if line.get(key).is_some() => return line,
                Some(line) if line.get("error").is_some() => {
                    panic!("the rclpy peer failed: {line}; lines so far: {:?}", self.seen)
                }
                Some(_) => continue,
                None => panic!(
                    "no line with {key:?} from the rclpy peer within {DELIVERY_TIMEOUT:?}; lines so far: {:?}",
                    self.seen
                ),
            }
        }
    }
}
