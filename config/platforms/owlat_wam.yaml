# NASA OWLAT: a 7-DOF Barrett WAM beside its terrain bin, with the same
# scoop as the UIUC testbed (the paper replicates it). The terrain uses the
# same tray frame as the UIUC testbed, so the same actions run unchanged.
platform:
  name: owlat_wam
  urdf: urdf/wam7_scoop.urdf
  tip_link: scoop_tip
  # WAM base 0.20 m outside the near wall, mid-length, on a deck 0.20 m
  # above the bin floor (shoulder 0.546 m up). OWLAT's exact mount is not
  # public; chosen by a scan (y -0.10..-0.35 m, z 0..0.5 m; docs/ARMS.md):
  # on higher decks the closing motion runs out of elbow range (sampled
  # grid: 93 % feasible at 0.20 m, 15 % at 0.35 m, 0 % at 0.50 m).
  base_in_tray: {xyz: [0.45, -0.20, 0.20], rpy_deg: [0.0, 0.0, 90.0]}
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
  collision:
    # The scoop as the polyline of these URDF links (urdf/make_urdf.py):
    # flange face, heel of the scoop's bottom, lip.
    scoop_links: [tool0, scoop_heel, scoop_tip]
    arm_radius: 0.05           # m: links as a tube this thick around their frames
