# The tray divided into two or three regions of different materials.
name: partition
composition: partition
fill: [0.05, 0.10]
features:
  mounds: [1, 4]
  mound_height: [-0.03, 0.08]
  mound_radius: [0.04, 0.14]
  ridges: [0, 2]
  ridge_height: [0.01, 0.05]
  ridge_width: [0.02, 0.06]
  tilt_deg: [0, 8]
  roughness: 0.004
