# Scooping parameters every node shares, as a ROS 2 parameter file: rclpy
# tools can load it with --params-file, and our nodes read the same keys.
#
# Tray frame: origin at a tray corner on the floor, x along the 0.9 m side,
# y along the 0.6 m side, z up. The paper's grid is 15 x (3 cm) by 12 y
# (2 cm) by 8 yaws (45 deg) by 4 depths (3-8 cm) by 2 stiffness levels =
# 11,520 actions; here it is centred in the tray.
/**:
  ros__parameters:
    scoop:
      action_grid:
        frame_id: tray
        x: {start: 0.24, stop: 0.66, count: 15}       # m
        y: {start: 0.19, stop: 0.41, count: 12}       # m
        yaw_deg: {start: 0.0, stop: 315.0, count: 8}  # drag direction
        depth: {start: 0.03, stop: 0.08, count: 4}    # m below the surface
        stiffness_levels: [soft, hard]                # index order
      trajectory:
        attack_angle_deg: 135.0
        drag_length: 0.06        # m
        close_angle_deg: 190.0
        lift_height: 0.02        # m
      stiffness:
        # Level name -> gains (N/m, N m/rad). A mapping, not a list of
        # mappings: rcl accepts only scalars and lists of scalars.
        levels:
          soft: {linear: 250.0, torsional: 6.0}
          hard: {linear: 750.0, torsional: 20.0}
