<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- The ROS 2 Jazzy wheels of the Python registry carry no tf2_msgs. This is
       its TFMessage alone, with the definition of ros2/geometry2's tf2_msgs
       (same package, type name and fields, so the same DDS type
       tf2_msgs::msg::dds_::TFMessage_), built by scripts/setup.sh for the
       rclpy tests only. A real Jazzy install has the full package. -->
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>TFMessage of tf2_msgs, for the suite's rclpy tests where no tf2_msgs is installed.</description>
  <maintainer email="maintainers@example.invalid">kCMD scooping maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
