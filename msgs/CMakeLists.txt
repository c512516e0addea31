cmake_minimum_required(VERSION 3.8)
project(scoop_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ScoopAction.msg"
  "msg/ActionGrid.msg"
  "msg/PatchBatch.msg"
  "msg/ScoopPredictions.msg"
  "msg/ScoopTrajectory.msg"
  "msg/ScoopResult.msg"
  "msg/EpisodeStatus.msg"
  "msg/ScoopTruth.msg"
  "srv/CaptureObservation.srv"
  "srv/MeasureVolume.srv"
  "srv/ResetTerrain.srv"
  "action/ExecuteScoop.action"
  "action/RunEpisode.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
