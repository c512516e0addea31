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
  # Parked out of the camera's view, scoop beside the base at 0.60 m
  # (blade down): where scoops start and the IK seed of every scoop.
  home: [0.751, -0.566, 0.093, 2.931, 0.071, 0.776, -0.792]
  tray: {size: [0.9, 0.6, 0.2], wall_clearance: 0.01}
  nominal_surface: 0.10
  # Under the camera, blade near level: the scoop's bottom centre at
  # (0.45, 0.30, 0.40), where the simulator renders it (config/sim.yaml).
  measurement_pose: {xyz: [0.50, 0.30, 0.40], scoop_angle_deg: 190.0, yaw_deg: 0.0}
  controller:
    joint_states_topic: /joint_states
    # Tool force/torque, as ros2_control's force_torque_sensor_broadcaster.
    wrench_topic: /force_torque_sensor_broadcaster/wrench
    joint_trajectory_topic: /arm_controller/joint_trajectory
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
    force_limit: 100.0         # N: stop above this tool force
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
