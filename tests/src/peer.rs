//! A peer process whose stdout is one JSON object a line (the Python peers
//! of tests/peers), read as the test goes.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;
use tokio::sync::mpsc;

use crate::{repo_root, ChildGuard, DELIVERY_TIMEOUT};

/// A running peer: its stdout as JSON lines. Stopped (SIGTERM, then
/// SIGKILL) when dropped.
pub struct JsonPeer {
    name: &'static str,
    lines: mpsc::UnboundedReceiver<Value>,
    seen: Vec<Value>,
    _process: ChildGuard,
}

impl JsonPeer {
    /// Starts `command` in the repository root, stdout piped.
    pub fn spawn(mut command: Command, name: &'static str) -> Self {
        let mut child = command
            .current_dir(repo_root())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("start {name}: {e}"));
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
            name,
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
                    panic!(
                        "{} failed: {line}; lines so far: {:?}",
                        self.name, self.seen
                    )
                }
                Some(_) => continue,
                None => panic!(
                    "no line with {key:?} from {} within {DELIVERY_TIMEOUT:?}; lines so far: {:?}",
                    self.name, self.seen
                ),
            }
        }
    }
}

/// `cyclone_peer.py <args>` (Cyclone DDS Python) with the peers' venv.
pub fn cyclone_peer(args: &[&str]) -> JsonPeer {
    let mut command = Command::new(crate::peer_python());
    command
        .arg(crate::peer_script("cyclone_peer.py"))
        .args(args);
    JsonPeer::spawn(command, "the Cyclone DDS peer")
}

/// `foxglove_peer.py <args>` (a Foxglove protocol client and MCAP reader)
/// with the peers' venv.
pub fn foxglove_peer(args: &[&str]) -> JsonPeer {
    let mut command = Command::new(crate::peer_python());
    command
        .arg(crate::peer_script("foxglove_peer.py"))
        .args(args);
    JsonPeer::spawn(command, "the Foxglove peer")
}

/// What foxglove_peer.py reads of the view's MCAP file `path`: channels,
/// messages per topic, the first of each decoded.
pub fn foxglove_mcap(path: &std::path::Path) -> Value {
    let out = Command::new(crate::peer_python())
        .arg(crate::peer_script("foxglove_peer.py"))
        .arg("mcap")
        .arg(path)
        .current_dir(repo_root())
        .output()
        .unwrap_or_else(|e| panic!("start foxglove_peer.py: {e}"));
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or_default();
    let value: Value = serde_json::from_str(last)
        .unwrap_or_else(|e| panic!("foxglove_peer.py mcap {}: {e}: {text}", path.display()));
    assert!(
        out.status.success() && value.get("error").is_none(),
        "foxglove_peer.py mcap {}: {value}; stderr: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    value
}
