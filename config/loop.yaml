# The adaptive loop's nodes: perception, model, planner, volume (config
# shared by the nodes and the in-process episode; the grid, trajectory
# shape and stiffness levels are in scoop.yaml, patch sizes in
# perception.yaml, the arm in platforms/).
perception:
  max_invalid_depth: 0.5   # share of depth pixels that may be NaN/0 before a frame is skipped
  capture_timeout_s: 20.0  # a CaptureObservation waits this long for a fresh frame
  settle_s: 0.0            # a captured frame is stamped at least this long after the request
  # Within an episode a patch is cropped again only where the tray map moved
  # since its crop (the rest keep their crop byte for byte, and the model
  # their CNN features). Changes are averaged over `window` x `window` cells
  # (2 cm: less than any scoop's width); height: signed mean, over 10x the
  # averaged per-cell depth noise at 0.8 m (~0.25 mm); colour: mean largest
  # channel change after matching the frame's exposure (noise ~8).
  # height_m: 0 crops every patch every time.
  recrop: {height_m: 0.003, colour: 30, window: 5}
model:
  keep_observations: 8     # recent observations whose patches are kept for conditioning
planner:
  policy: ucb              # ucb | greedy | reach | volmax | random, when a goal names none
  ucb_gamma: 2.0           # the paper's gamma
  max_attempts: 20         # budget when a goal gives 0
  max_plan_checks: 11520   # candidates tried in score order before an attempt gives up: the whole grid (~2 ms each)
  random_seed: 0           # the random policy's draws (with the episode id)
  scoop_shape: {width: 0.08, height: 0.035}  # what Vol-Max sweeps (sim.yaml's scoop)
  # A model node restarted mid-episode never predicts the observation it was
  # down for: after this wait the attempt captures anew, at most
  # prediction_captures observations in all.
  prediction_timeout_s: 20.0
  prediction_captures: 3
  # After a protective stop (a jam), pass over scoops that sweep the same
  # ground (drag midpoints within one drag length) at least as deep, less
  # the tolerance: what stopped the blade is still there. On the test
  # terrains a scoop within 3 cm of a jam and as deep jams 45 % of the
  # time, 0.9 % with no jam within 12 cm (README, "Stopped ground").
  stopped_ground: {avoid: true, depth_tolerance_m: 0.005}
volume:
  limits:
    min_valid_fraction: 0.8  # of the empty scoop's pixels that must have depth
    negative_floor_cm3: 5.0  # depth noise may read this far below empty
  image_timeout_s: 10.0    # a measurement waits this long for a scoop image
