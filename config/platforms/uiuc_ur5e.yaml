# UIUC testbed: a UR5e on a pedestal beside the long side of the
# 0.9 x 0.6 x 0.2 m tray (tray frame: origin at a floor corner, x along
# 0.9 m, y along 0.6 m, z up). Swapping the arm is a change of this file.
platform:
  name: uiuc_ur5e
  urdf: urdf/ur5e_scoop.urdf
  tip_link: scoop_tip
  # Arm base in the tray frame: 0.10 m outside the y = 0 wall, mid-length,
  # 0.30 m above the tray floor, x axis pointing into the tray. A scan of
  # placements (y -0.05..-0.20 m, z 0.3..0.6 m; docs/ARMS.md) finds 85-97 %
  # of a sampled grid feasible; this is among the best.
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
  collision:
    # The scoop as the polyline of these URDF links (urdf/make_urdf.py):
    # flange face, heel of the scoop's bottom, lip.
    scoop_links: [tool0, scoop_heel, scoop_tip]
    arm_radius: 0.05           # m: links as a tube this thick around their frames
