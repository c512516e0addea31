# scoop_sim_node: the simulator standing in for the RealSense camera over
# the tray (and, to come, the arm). A ROS 2 parameter file.
/sim/simulator:
  ros__parameters:
    sim_node:
      camera_rate_hz: 10.0     # colour + aligned depth, one stamp
      depth_encoding: 16UC1    # mm as RealSense publishes; 32FC1 for metres
      # The terrain at start, as /sim/reset_terrain names one: a terrain of
      # the paper's protocol by split and name (drawn from the dataset seed,
      # the same terrain and camera as `scoop dataset generate --seed 0`),
      # or `recipe` (config/terrains/<recipe>.yaml) + `materials` + `seed`.
      terrain:
        split: test
        name: layers_rock+paper_balls
        dataset_seed: 0
      # Simulated seconds per wall-clock second: /clock and every stamp of
      # this node run this fast (nodes honouring use_sim_time follow).
      real_time_factor: 1.0
      arm:
        control_rate_hz: 100.0   # physics, /joint_states, wrench, /tf, /clock
        speed_tolerance: 2.0     # x velocity limit a command may ask for; more is refused
        # The arm's compliance until a controller announces its goal's
        # (/scoop/executing_trajectory): what decides whether the blade
        # rides over an obstacle or pushes it.
        default_stiffness: hard
        wrench_frame: tool0      # the F/T sensor's frame
        contact:
          rigid_stiffness: 5000.0    # N/m, floor / jammed obstacle on a position-controlled arm
          exit_height: 0.01          # m above the entry surface: the scoop is out of the soil
          close_threshold_deg: 3.0   # scoop angle rise that counts as closing
          entry_speed: 0.005         # m/s of descent below the surface that starts a scoop
          dump_height: 0.10          # m clear of the soil: a scoop lifted higher since its last scoop was carried off and emptied
        # At the measurement pose (platform file) within these, and still:
        # the scoop camera publishes the contents.
        measurement_position_tolerance: 0.005   # m
        measurement_angle_tolerance_deg: 2.0
        still_speed: 0.01                       # rad/s
