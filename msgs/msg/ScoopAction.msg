# One scoop of the paper's action space, defined in the tray frame and
# independent of the arm that executes it.
#
# The scoop starts at (x, y) on the terrain surface, penetrates at the fixed
# attack angle to `depth` below that surface, drags along `yaw`, closes and
# lifts (see ScoopTrajectory for the timed tool path).

uint8 STIFFNESS_SOFT=0
uint8 STIFFNESS_HARD=1

float64 x                    # m, start point in the tray frame
float64 y                    # m, start point in the tray frame
float64 yaw                  # rad, drag direction about the tray z axis
float64 depth                # m, penetration below the surface at (x, y)
uint8 stiffness              # STIFFNESS_SOFT or STIFFNESS_HARD
float64 linear_stiffness     # N/m of the impedance controller for this scoop
float64 torsional_stiffness  # N m/rad
int32 grid_index             # index into the ActionGrid, -1 if off the grid
