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
