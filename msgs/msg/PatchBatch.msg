# Local RGB-D patches cropped from one observation, one per (x, y, yaw).
#
# Patch i starts at (x[i], y[i]) in the tray frame, is aligned with yaw[i]
# (rows run along the scoop direction, starting at the scoop location) and
# covers `length` x `width` metres. Depth is height relative to the terrain
# surface at the patch's start point, as the model expects.

string ENCODING_RGB8_DEPTH16=rgb8_depth16

std_msgs/Header header       # stamp of the source image; frame_id = tray frame
uint64 observation_id
# Within an episode a scoop changes only the patches over the ground it
# moved; a batch may then carry just those, on top of an earlier one.
uint64 base_observation_id   # 0: every patch of the grid is here; else the patches not here are those of that observation, byte for byte
uint32[] patch_index         # grid position of each patch here (and of x, y, yaw), ascending; empty: every patch, in grid order
float64[] x                  # m
float64[] y                  # m
float64[] yaw                # rad
uint32 rows                  # pixels along the scoop direction
uint32 cols                  # pixels across it
float64 length               # m covered by the rows
float64 width                # m covered by the columns
string encoding              # layout of data, e.g. ENCODING_RGB8_DEPTH16
float32 depth_scale          # m per depth unit
# Patches back to back. For rgb8_depth16 each patch is rows*cols*3 bytes of
# RGB (row-major, interleaved) followed by rows*cols little-endian int16
# relative heights (multiply by depth_scale for metres).
uint8[] data
