//! The controller node and its arm double as processes, for the DDS tests
//! that drive them (ours in dds/controller_node.rs, rclpy's in
//! dds/rclpy_interop.rs).

use std::path::PathBuf;
use std::time::Duration;

use futures::StreamExt;
use scoop_controller::{interfaces, Platform};
use scoop_core::{ActionGrid, ImpedanceGains, ScoopConfig};
use scoop_msgs::action::ExecuteScoopGoal;
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::std_msgs::Header;
use scoop_ros::names::frames;

use crate::{repo_root, spawn_node, ChildGuard};

/// The shipped UIUC UR5e platform file.
pub const UR5E: &str = "config/platforms/uiuc_ur5e.yaml";
/// Mock-arm soil: surface 0.10 m, 150 N/m.
pub const SOIL: [&str; 4] = ["--soil-surface", "0.10", "--soil-stiffness", "150"];

/// A shipped platform file with some text replaced, written to a folder of
/// its own: the joint-state watchdog relaxed from 0.1 s to 0.5 s, because a
/// loaded 2-core CI machine can stall a process for more than 0.1 s.
pub struct PlatformFile {
    dir: PathBuf,
    pub path: PathBuf,
    pub platform: Platform,
}

impl PlatformFile {
    pub fn new(shipped: &str, domain: u16, edits: &[(&str, &str)]) -> Self {
        let root = repo_root();
        let mut text = std::fs::read_to_string(root.join(shipped)).unwrap();
        for (from, to) in [("joint_state_timeout: 0.1 ", "joint_state_timeout: 0.5 ")]
            .iter()
            .chain(edits)
        {
            assert!(text.contains(from), "{shipped} has no {from:?}");
            text = text.replace(from, to);
        }
        let dir = std::env::temp_dir().join(format!(
            "scoop_controller_node_{}_{domain}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("platform.yaml");
        std::fs::write(&path, text).unwrap();
        let platform = Platform::load(&path, &root).unwrap();
        Self {
            dir,
            path,
            platform,
        }
    }

    /// A node binary of the workspace on this platform file, in `domain`.
    pub fn spawn(&self, bin: &str, domain: u16, args: &[&str]) -> ChildGuard {
        let mut all = vec![
            std::ffi::OsString::from("--platform"),
            self.path.clone().into_os_string(),
        ];
        all.extend(args.iter().map(std::ffi::OsString::from));
        spawn_node(bin, domain, all)
    }

    /// The mock arm (with `arm_args`) and the controller node.
    pub fn spawn_arm_and_controller(&self, domain: u16, arm_args: &[&str]) -> [ChildGuard; 2] {
        [
            self.spawn("scoop_mock_arm", domain, arm_args),
            self.spawn("scoop_controller", domain, &[]),
        ]
    }
}

impl Drop for PlatformFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The planned scoop of a deep, hard action in the middle of the tray.
pub fn scoop_goal(platform: &Platform) -> ExecuteScoopGoal {
    let config = ScoopConfig::paper_defaults();
    let grid = ActionGrid::new(&config.action_grid, &config.stiffness).unwrap();
    let mut a = grid.action(0).unwrap();
    (a.x, a.y, a.yaw, a.depth, a.gains) = (0.40, 0.30, 0.0, 0.05, ImpedanceGains::PAPER_HARD);
    let t = platform
        .timed_trajectory(&a, 0.10, &config.trajectory)
        .unwrap();
    let header = Header::new(Time::now(), frames::TRAY);
    ExecuteScoopGoal {
        trajectory: interfaces::trajectory_msg(&t, &scoop_ros::convert::action_to_msg(&a), header),
    }
}

/// The newest joint positions, in the platform's order: reads for half a
/// second past the queued states.
pub async fn newest_joints(
    joint_states: &ros2_client::Subscription<JointState>,
    platform: &Platform,
) -> Vec<f64> {
    let stream = joint_states.async_stream();
    futures::pin_mut!(stream);
    let mut newest = None;
    let window = tokio::time::sleep(Duration::from_millis(500));
    tokio::pin!(window);
    loop {
        tokio::select! {
            Some(Ok((s, _))) = stream.next() => newest = Some(s),
            _ = &mut window => break,
        }
    }
    interfaces::joints_in_order(platform, &newest.expect("joint states keep coming")).unwrap()
}

/// Largest joint motion between two newest states one second apart: ~0
/// once the arm holds still.
pub async fn joint_motion_over_a_second(
    joint_states: &ros2_client::Subscription<JointState>,
    platform: &Platform,
) -> f64 {
    let a = newest_joints(joint_states, platform).await;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let b = newest_joints(joint_states, platform).await;
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
