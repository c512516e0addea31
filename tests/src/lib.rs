//! Support for the cross-crate tests: the private-network guard every DDS
//! test starts with, the independent Python peers (Cyclone DDS, rclpy on
//! Fast DDS), the controller node as a process, and sample messages.

use std::path::PathBuf;
use std::time::Duration;

pub mod controller;
pub mod goldens;
pub mod peer;
pub mod rclpy;
pub mod view;

/// Panics unless this process runs in a network namespace whose only
/// interface is loopback. DDS tests call this first, so that running them
/// outside `scripts/netns-run` fails instead of sending discovery traffic on
/// a real network.
pub fn require_private_network() {
    let dev = std::fs::read_to_string("/proc/net/dev").expect("/proc/net/dev is readable");
    let interfaces: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .collect();
    assert_eq!(
        interfaces,
        ["lo"],
        "DDS tests must run in a private network namespace: use scripts/netns-run \
         (interfaces visible here: {interfaces:?})"
    );
}

/// Repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The Python interpreter with the test peers installed (`cyclonedds`,
/// `rosbags`, numpy): `$SCOOP_PYTHON`, else the venv scripts/setup.sh makes.
pub fn peer_python() -> PathBuf {
    if let Some(p) = std::env::var_os("SCOOP_PYTHON") {
        return PathBuf::from(p);
    }
    let home = std::env::var_os("HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/root"));
    let venv = home.join(".cache/scoop/venv/bin/python");
    assert!(
        venv.exists(),
        "Python test peers not installed: run scripts/setup.sh (or set SCOOP_PYTHON); looked for {}",
        venv.display()
    );
    venv
}

/// Path of a peer script in tests/peers.
pub fn peer_script(name: &str) -> PathBuf {
    repo_root().join("tests/peers").join(name)
}

/// Logging for tests: RustDDS warns on every datagram over 1500 bytes, so
/// keep it at error unless RUST_LOG says otherwise.
pub fn init_logging() {
    let _ = env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(
        "warn,rustdds=error,rustdds::discovery::discovery_db=off,ros2_client=warn",
    ))
    .is_test(true)
    .try_init();
}

/// Held by tests whose assertions compare timings (a node's control loop
/// against the in-process executor): cargo runs a binary's tests in
/// parallel, and two simulator + controller pairs on 2 cores starve each
/// other's 100 Hz loops (seen in CI: a hard scoop 4.5 mm deeper than in
/// process while the WAM test ran beside it).
pub fn timing_sensitive() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    // A failed test poisons the lock; the next one still runs alone.
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Generous bound for discovery plus delivery on a loaded 2-core machine.
pub const DELIVERY_TIMEOUT: Duration = Duration::from_secs(30);

/// A binary of this workspace, built beside the test binaries
/// (`target/<profile>/<name>`; scripts/test.sh builds all targets first).
pub fn workspace_bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let bin = dir.join(name);
    assert!(
        bin.exists(),
        "{} not built: run `cargo build --release --workspace --all-targets` first",
        bin.display()
    );
    bin
}

/// A node binary of this workspace as its own process in ROS domain
/// `domain`, localhost-only, from the repository root, its log on the
/// test's stderr.
pub fn spawn_node<I, S>(bin: &str, domain: u16, args: I) -> ChildGuard
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let child = std::process::Command::new(workspace_bin(bin))
        .current_dir(repo_root())
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .env(
            "RUST_LOG",
            "info,rustdds=error,rustdds::discovery::discovery_db=off,ros2_client=error",
        )
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .unwrap_or_else(|e| panic!("start {bin}: {e}"));
    ChildGuard(child)
}

/// A child process this test started: stopped with SIGTERM (then killed
/// after a grace period) when the guard drops, pass or fail.
pub struct ChildGuard(pub std::process::Child);

impl ChildGuard {
    /// Waits for the process to end by itself; nothing is signalled after.
    pub fn wait(self) -> std::process::ExitStatus {
        let mut me = std::mem::ManuallyDrop::new(self);
        let status = me.0.wait().expect("wait for a child");
        // SAFETY: `me` is never used or dropped again.
        unsafe { std::ptr::drop_in_place(&mut me.0) };
        status
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let pid = self.0.id().to_string();
        let _ = std::process::Command::new("kill")
            .args(["-TERM", &pid])
            .status();
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while std::time::Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The last `depth` samples a latched topic delivers to a new reader.
/// RustDDS's writer may hand a late joiner more than its history depth
/// (samples not yet dropped from its cache), oldest first: everything that
/// arrives until the topic falls quiet is read, the newest kept.
pub async fn latched<T: scoop_msgs::RosMessage + 'static>(
    node: &mut scoop_ros::SuiteNode,
    topic: &str,
    depth: usize,
) -> Vec<T> {
    let sub = node
        .subscription::<T>(topic, scoop_ros::qos::latched_history_qos(depth))
        .unwrap();
    let mut got = vec![];
    let started = std::time::Instant::now();
    loop {
        let quiet = if got.is_empty() {
            DELIVERY_TIMEOUT
        } else {
            Duration::from_millis(1500)
        };
        match tokio::time::timeout(quiet, sub.async_take()).await {
            Ok(Ok((m, _))) => got.push(m),
            Ok(Err(_)) => continue,
            Err(_) => break,
        }
        if started.elapsed() > DELIVERY_TIMEOUT {
            break;
        }
    }
    let skip = got.len().saturating_sub(depth);
    got.into_iter().skip(skip).collect()
}

/// The samples of a topic heard live from now on, the `keep` most recent.
///
/// For large samples (a 7.4 MB PatchBatch) a reader should be there before
/// they are published: a reader that joins later gets them from the
/// writer's history, in 256-byte fragments, and what a burst loses is
/// repaired at most 256 fragments a heartbeat: on a loaded 2-core machine,
/// longer than a test should wait.
pub struct Heard<T> {
    heard: std::sync::Arc<std::sync::Mutex<std::collections::VecDeque<T>>>,
    task: tokio::task::JoinHandle<()>,
}

impl<T: scoop_msgs::RosMessage + Send + 'static> Heard<T> {
    /// Starts listening (reliable, volatile: no history) on the caller's
    /// tokio runtime.
    pub fn listen(node: &mut scoop_ros::SuiteNode, topic: &str, keep: usize) -> Self {
        let sub = node
            .subscription::<T>(topic, scoop_ros::qos::default_qos())
            .unwrap();
        let heard = std::sync::Arc::new(std::sync::Mutex::new(std::collections::VecDeque::new()));
        let into = heard.clone();
        let task = tokio::spawn(async move {
            loop {
                if let Ok((m, _)) = sub.async_take().await {
                    let mut kept = into.lock().unwrap();
                    kept.push_back(m);
                    if kept.len() > keep.max(1) {
                        kept.pop_front();
                    }
                }
            }
        });
        Self { heard, task }
    }

    /// The first kept sample `wanted` accepts, taken out, once heard
    /// (within [`DELIVERY_TIMEOUT`]).
    pub async fn find(&self, wanted: impl Fn(&T) -> bool) -> Option<T> {
        let started = std::time::Instant::now();
        loop {
            {
                let mut kept = self.heard.lock().unwrap();
                if let Some(at) = kept.iter().position(&wanted) {
                    return kept.remove(at);
                }
            }
            if started.elapsed() > DELIVERY_TIMEOUT {
                return None;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

impl<T: Clone> Heard<T> {
    /// The samples kept now, oldest first.
    pub fn kept(&self) -> Vec<T> {
        self.heard.lock().unwrap().iter().cloned().collect()
    }
}

/// Every patch of observation `id` from the PatchBatches in `batches`: a
/// batch of changed patches on top of the one it names, down to one with
/// every patch.
pub fn complete_patches(
    batches: &[scoop_msgs::msg::PatchBatch],
    id: u64,
) -> Result<scoop_perception::Patches, String> {
    let batch = batches
        .iter()
        .find(|b| b.observation_id == id)
        .ok_or_else(|| format!("no PatchBatch of observation {id} heard"))?;
    let decoded =
        scoop_perception::observation::patches_from_batch(batch).map_err(|e| e.to_string())?;
    let base = match &decoded.delta {
        None => return Ok(decoded.patches),
        Some(d) => complete_patches(batches, d.base)?,
    };
    decoded.on_top_of(&base).map_err(|e| e.to_string())
}

impl<T> Drop for Heard<T> {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// The shipped action grid (config/scoop.yaml).
pub fn shipped_grid() -> scoop_core::ActionGrid {
    let scoop: scoop_core::ScoopConfig =
        scoop_core::ParamFile::load(&repo_root().join("config/scoop.yaml"))
            .expect("config/scoop.yaml loads")
            .get("/scoop/test", "scoop")
            .expect("its scoop section");
    scoop_core::ActionGrid::new(&scoop.action_grid, &scoop.stiffness).expect("a valid grid")
}

/// The PatchBatch the perception library makes of `frame` seen from
/// `pose` as an episode's first observation, with the shipped config: what
/// the perception node must publish for it.
pub fn library_patch_batch(
    frame: &scoop_core::RgbdFrame,
    pose: &nalgebra::Isometry3<f64>,
    header: scoop_msgs::std_msgs::Header,
    observation_id: u64,
) -> scoop_msgs::msg::PatchBatch {
    use scoop_perception::observation::{grid_poses, TrayObserver};
    let root = repo_root();
    let config = scoop_perception::PerceptionConfig::load(&root.join("config/perception.yaml"))
        .expect("config/perception.yaml loads");
    let node_config: scoop_perception::node_config::PerceptionNodeConfig =
        scoop_core::config::load_yaml_section(&root.join("config/loop.yaml"), "perception")
            .expect("config/loop.yaml's perception section");
    let mut observer = TrayObserver::new(config, grid_poses(&shipped_grid()), node_config.recrop);
    let (observation, _) = observer.observe(frame, pose);
    scoop_perception::to_patch_batch(
        &observation.patches,
        observer.poses(),
        header,
        observation_id,
    )
}
