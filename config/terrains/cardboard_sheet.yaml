# A rigid cardboard sheet covering a flat bed: nothing can be scooped.
name: cardboard_sheet
composition: single
materials: [cardboard_sheet]
fill: [0.04, 0.07]
features:
  mounds: [0, 0]
  mound_height: [0, 0]
  mound_radius: [0.05, 0.05]
  ridges: [0, 0]
  ridge_height: [0, 0]
  ridge_width: [0.02, 0.02]
  tilt_deg: [0, 2]
  roughness: 0.001
