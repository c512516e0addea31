# Terrain simulator settings (docs/SIMULATOR.md). Plain YAML.
tray:
  length: 0.9          # m, along tray x
  width: 0.6           # m, along tray y
  wall_height: 0.2     # m
  cell: 0.002          # m, heightfield resolution
scoop:
  width: 0.08          # m, mouth width (OWLAT's scoop is 0.08 m too)
  length: 0.10         # m, bottom from heel to lip
  wall_height: 0.035   # m, back-wall height: sets the holdable volume (max ~260 cm^3)
  edge_thickness: 0.003
  swell: 1.1           # bulking of cut material
  # Fraction of the cut that flows over the lip into the scoop rather than
  # being bulldozed ahead, times each material's intake: the calibration
  # knob for the volume distribution (scoop dataset stats).
  intake_scale: 0.38
physics:
  gravity: 9.81
  rake_deg: 45.0       # blade angle to the horizontal at the paper's 135 deg attack
  substep: 0.002       # m of reference path per physics step
  control_period: 0.002  # s, impedance law update (same law as the controller)
  jam_lag: 0.045       # m, along-track tip lag at which the scoop stalls (jammed)
  force_limit: 60.0    # N, protective stop of the arm
  repeatability: 0.001 # m, robot position noise per scoop
  relax_iterations: 15   # sweeps after a scoop (SIM_MODEL: <= 40); measured: 15 keeps physics > 100 scoops/s
camera:
  width: 640
  height: 480
  fx: 600.0
  fy: 600.0
  cx: 319.5
  cy: 239.5
  position: [0.45, 0.30, 1.05]   # m, optical centre in the tray frame
  tilt_jitter_deg: 0.5           # per terrain
  depth_noise: {a: 0.0012, b: 0.0019, z0: 0.4}   # axial sd = a + b (z - z0)^2
  depth_quantum: 0.001           # m
  dark_dropout: 0.2              # dropout probability on albedo < 60
  edge_dropout: 0.3              # dropout probability at depth edges > 2 cm
  exposure_jitter: 0.05
  white_balance_jitter: 0.03
  read_noise: 2.0                # DN
  shot_noise: 0.6                # DN per sqrt(DN)
measurement:
  # Where the arm presents the scoop to the camera for measuring: the scoop
  # bottom's centre in the tray frame, opening up.
  pose: [0.45, 0.30, 0.40]
