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
  # Parked out of the camera's view, scoop beside the base at 0.55 m
  # (blade down): where scoops start and the IK seed of every scoop.
  home: [-0.896, -2.023, 2.035, 1.56, 1.571, -0.896]
  tray: {size: [0.9, 0.6, 0.2], wall_clearance: 0.01}
  # Nominal surface height for grid verdicts when no depth map is given (m).
  nominal_surface: 0.10
  # Under the camera, blade near level: the scoop's bottom centre at
  # (0.45, 0.30, 0.40), where the simulator renders it (config/sim.yaml).
  measurement_pose: {xyz: [0.50, 0.30, 0.40], scoop_angle_deg: 190.0, yaw_deg: 0.0}
  controller:
    joint_states_topic: /joint_states
    # Tool force/torque, as ros2_control's force_torque_sensor_broadcaster.
    wrench_topic: /force_torque_sensor_broadcaster/wrench
    joint_trajectory_topic: /scaled_joint_trajectory_controller/joint_trajectory
    forward_position_topic: /forward_position_controller/commands
    command_interface: joint_trajectory
    rate_hz: 100.0             # impedance loop and command stream
    jam_lag: 0.045             # m: tip trailing its reference along the drag -> jammed (the simulator's rule)
    settle_tolerance: 0.01     # rad: arrived when every joint is this close to the last command
    settle_timeout: 2.0        # s: then the scoop times out
    protective_stop_topic: /arm/protective_stop   # std_msgs/String from the driver: the reason
  safety:
    joint_state_timeout: 0.1   # s: stop when /joint_states is older than this
    # The box (tray frame) the scoop must stay in: the tray, the space
    # above it up to 0.10 m below the camera (1.05 m), and the parking
    # spot beside the arm.
    workspace: {min: [-0.05, -0.45, 0.0], max: [0.95, 0.65, 0.95]}
    force_limit: 150.0         # N: stop above this tool force
    # rad: a joint this far past its limit (a compliant arm yields a
    # little past one under the soil before its protective stop holds it)
    # is planned from the limit, as MoveIt's start-state bounds fix does.
    start_bounds_tolerance: 0.05
    # m: an arm this far past the workspace or clearance rules (the soil
    # can push a compliant scoop into a wall before the stop holds it) is
    # moved back out by moves that never take it deeper (a UR's recovery
    # mode); further past, nothing is planned from it.
    recovery_tolerance: 0.02
  collision:
    # The scoop as the polyline of these URDF links (urdf/make_urdf.py):
    # flange face, heel of the scoop's bottom, lip.
    scoop_links: [tool0, scoop_heel, scoop_tip]
    arm_radius: 0.05           # m: links as a tube this thick around their frames
    # m more kept when a scoop's compliant path is planned (the command
    # guard keeps arm_radius): room for the arm to yield to the soil.
    planning_padding: 0.005
