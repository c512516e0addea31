//! The real ROS 2 Jazzy peer: tests/peers/rclpy_peer.py, rclpy on
//! rmw_fastrtps_cpp with scoop_msgs colcon-built from msgs/.

use std::process::Command;

use crate::peer::JsonPeer;
use crate::repo_root;

/// `rclpy_peer.py <args>` in ROS domain `domain` through scripts/jazzy-run,
/// on rmw_fastrtps_cpp. The caller checks the private network first.
pub fn rclpy_peer(domain: u16, args: &[&str]) -> JsonPeer {
    let mut command = Command::new(repo_root().join("scripts/jazzy-run"));
    command
        .arg("python3")
        .arg(repo_root().join("tests/peers/rclpy_peer.py"))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
        .env_remove("ROS_LOCALHOST_ONLY")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE");
    JsonPeer::spawn(command, "the rclpy peer")
}
