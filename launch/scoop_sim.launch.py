"""The suite on the simulator, as launch_scripts/suite.sh starts it, for
users with ROS 2 Jazzy who want ros2 launch, rviz and ros2 bag alongside:

    ros2 launch launch/scoop_sim.launch.py platform:=config/platforms/owlat_wam.yaml

scoop_sim_node stands in for the camera and the arm; the rest is
scoop_suite.launch.py. Calibrate the empty scoop once the simulator is up:
`scoop volume calibrate --platform <platform> --out out/suite/empty_scoop.json`
(the volume node exits without a calibration; start this file again, or
that node alone, afterwards).
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    here = os.path.dirname(os.path.abspath(__file__))
    platform = DeclareLaunchArgument("platform", default_value="config/platforms/uiuc_ur5e.yaml")
    sim = ExecuteProcess(
        cmd=[
            os.path.join(os.environ.get("SCOOP_BIN", "target/release"), "scoop_sim_node"),
            "--platform",
            LaunchConfiguration("platform"),
        ],
        output="screen",
    )
    suite = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(here, "scoop_suite.launch.py")),
        launch_arguments={"platform": LaunchConfiguration("platform")}.items(),
    )
    return LaunchDescription([platform, sim, suite])
