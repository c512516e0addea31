# UIUC testbed: a UR5e on a pedestal beside the long side of the
# 0.9 x 0.6 x 0.2 m tray (tray frame: origin at a floor corner, x along
# 0.9 m, y along 0.6 m, z up). Swapping the arm is a change of this file.
platform:
  name: uiuc_ur5e
  urdf: urdf/ur5e_scoop.urdf
  tip_link: scoop_tip
  # Arm base in the tray frame: 0.10 m outside the y = 0 wall, mid-length,
  # 0.30 m above the tray floor, x axis pointing into the tray. Chosen by a
  # scan of placements (y -0.1..-0.25, z 0.3..0.8): the most reachable one.
  base_in_tray: {xyz: [0.45, -0.10, 0.30], rpy_deg: [0.0, 0.0, 90.0]}
  # A comfortable elbow-up configuration over the tray, the IK seed of every scoop.
  home: [0.0, -1.3, 1.6, -1.87, -1.5708, 0.0]
  tray: {size: [0.9, 0.6, 0.2], wall_clearance: 0.01}
  # Nominal surface height for grid verdicts when no depth map is given (m).
  nominal_surface: 0.10
  measurement_pose: {xyz: [0.45, 0.05, 0.45], scoop_angle_deg: 190.0, yaw_deg: 90.0}
  controller:
    joint_trajectory_topic: /scaled_joint_trajectory_controller/joint_trajectory
    forward_position_topic: /forward_position_controller/commands
    command_interface: joint_trajectory
  safety:
    joint_state_timeout: 0.1   # s: stop when /joint_states is older than this
    force_limit: 150.0         # N: stop above this tool force
