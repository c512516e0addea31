"""The scooping suite on real hardware, for users with ROS 2 Jazzy.

    ros2 launch launch/scoop_suite.launch.py platform:=config/platforms/uiuc_ur5e.yaml

Starts what launch_scripts/suite.sh starts, minus the simulator: the camera
and arm drivers are yours (realsense2_camera with align_depth, and
ur_robot_driver for a UR5e, or OWLAT's WAM interface), publishing the
topics named in nodes/ros/src/names.rs and the platform file. Run from the
repository root after `cargo build --release`; the binaries are found in
SCOOP_BIN (scripts/env.sh sets it). Record the empty scoop first with
`scoop volume calibrate --platform <platform>`.

Arguments match the shell launcher's: platform, checkpoint, journal,
calibration, out_dir; SCOOP_USE_SIM_TIME=1 in the environment runs every
node on /clock.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def _bin(name):
    return os.path.join(os.environ.get("SCOOP_BIN", "target/release"), name)


def generate_launch_description():
    args = {
        "platform": "config/platforms/uiuc_ur5e.yaml",
        "checkpoint": "checkpoints/kcmd-seed0",
        "journal": "out/suite/model_journal.jsonl",
        "calibration": "out/suite/empty_scoop.json",
        "out_dir": "out/suite/episodes",
    }
    declared = [DeclareLaunchArgument(k, default_value=v) for k, v in args.items()]
    c = {k: LaunchConfiguration(k) for k in args}
    sim_time = ["--use-sim-time"] if os.environ.get("SCOOP_USE_SIM_TIME") == "1" else []
    nodes = [
        ExecuteProcess(cmd=[_bin("scoop_controller"), "--platform", c["platform"]] + sim_time, output="screen"),
        ExecuteProcess(cmd=[_bin("scoop_perception_node")] + sim_time, output="screen"),
        ExecuteProcess(
            cmd=[_bin("scoop_model_node"), "--checkpoint", c["checkpoint"], "--journal", c["journal"]] + sim_time,
            output="screen",
        ),
        ExecuteProcess(cmd=[_bin("scoop_volume_node"), "--calibration", c["calibration"]] + sim_time, output="screen"),
        ExecuteProcess(
            cmd=[_bin("scoop_planner"), "--platform", c["platform"], "--out-dir", c["out_dir"]] + sim_time,
            output="screen",
        ),
    ]
    return LaunchDescription(declared + nodes)
