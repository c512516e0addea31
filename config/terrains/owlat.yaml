# OWLAT-like terrain: an unscoopable, rugged Comet block with fine Regolith
# mounds of comparable height beside it.
name: owlat
composition: single
materials: [regolith]
fill: [0.03, 0.05]
features:
  mounds: [3, 5]
  mound_height: [0.05, 0.09]
  mound_radius: [0.05, 0.09]
  ridges: [0, 1]
  ridge_height: [0.01, 0.03]
  ridge_width: [0.03, 0.05]
  tilt_deg: [0, 3]
  roughness: 0.004
comet:
  coverage: [0.35, 0.5]
  height: [0.07, 0.11]
  ruggedness: 0.025
  rugged_scale: 0.04
