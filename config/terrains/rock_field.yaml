# Rocks of 5-10 cm, partly buried in a granular bed (the bed material is the
# recipe's material; the rocks use the library's "rock").
name: rock_field
composition: single
fill: [0.04, 0.08]
features:
  mounds: [0, 2]
  mound_height: [0.01, 0.04]
  mound_radius: [0.05, 0.12]
  ridges: [0, 0]
  ridge_height: [0, 0]
  ridge_width: [0.02, 0.02]
  tilt_deg: [0, 5]
  roughness: 0.003
rocks:
  count: [25, 45]
  size: [0.05, 0.10]
  buried: [0.2, 0.6]
