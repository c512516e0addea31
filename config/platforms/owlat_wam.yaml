# NASA OWLAT: a 7-DOF Barrett WAM over its terrain. The terrain uses the
# same tray frame as the UIUC testbed, so the same actions run unchanged.
# OPEN (issue #5): with this placement and the scoop mounted along the
# toolplate z axis almost no grid action is feasible (seen: ~0 %, a scan
# of 12 placements reached at most 18 %); the scoop mount on the WAM's
# toolplate and the base pose still need to be worked out.
platform:
  name: owlat_wam
  urdf: urdf/wam7_scoop.urdf
  tip_link: scoop_tip
  # WAM base beside the terrain, mid-length, raised 0.35 m above the floor.
  base_in_tray: {xyz: [0.45, -0.20, 0.35], rpy_deg: [0.0, 0.0, 90.0]}
  home: [0.0, 0.9, 0.0, 1.8, 0.0, 0.4, 0.0]
  tray: {size: [0.9, 0.6, 0.2], wall_clearance: 0.01}
  nominal_surface: 0.10
  measurement_pose: {xyz: [0.45, 0.05, 0.5], scoop_angle_deg: 190.0, yaw_deg: 90.0}
  controller:
    joint_trajectory_topic: /arm_controller/joint_trajectory
    forward_position_topic: /forward_position_controller/commands
    command_interface: joint_trajectory
  safety:
    joint_state_timeout: 0.1   # s: stop when /joint_states is older than this
    force_limit: 100.0         # N: stop above this tool force
