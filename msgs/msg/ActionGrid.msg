# The discrete set of candidate scoops (the paper's 15 x 12 x 8 x 4 x 2 grid).
#
# Action index, row-major with stiffness fastest:
#   index = (((ix * n_y + iy) * n_yaw + iyaw) * n_depth + idepth) * n_stiffness + istiff
# ScoopPredictions.mean/std and ScoopAction.grid_index use this order.

string frame_id                  # frame of x, y, yaw (the tray frame)
float64[] x                      # m
float64[] y                      # m
float64[] yaw                    # rad
float64[] depth                  # m
float64[] linear_stiffness       # N/m, one entry per stiffness level
float64[] torsional_stiffness    # N m/rad, same length as linear_stiffness
