# Patch cropping (perception). A patch starts at the scoop location, is
# aligned with the yaw (rows run along the drag direction) and covers the
# ground the scoop works: penetration (up to 8 cm at 45 deg) plus the 6 cm
# drag, with margin, by the scoop's 8 cm width plus margin.
# Sizes chosen so one patch pixel (5 mm x 3.75 mm) is about the terrain's
# height-map cell (4 mm): finer would only resample, coarser loses grain.
patch:
  rows: 32          # pixels along the drag direction
  cols: 32          # pixels across
  length: 0.16      # m covered by the rows
  width: 0.12       # m covered by the columns
heightmap:
  cell: 0.004       # m, tray height-map resolution built from RGB-D
  extent: [0.9, 0.6]  # m, tray size (x, y)
