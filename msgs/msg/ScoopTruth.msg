# The simulator's ground truth of one scoop (scoop_sim_node), which no
# sensor on a real arm reports: what the physics did. Published when a
# scoop ends (the tool is back out of the soil, or it jammed).

std_msgs/Header header              # stamp: when the scoop ended (sim time)
string terrain_name
uint8 status                        # ScoopResult.STATUS_* (SUCCEEDED or JAMMED)
string reason                       # why it jammed; empty on success
string[] materials                  # names, one per entry of contents_cm3
float64[] contents_cm3              # held after lifting, per material
float64 volume_cm3                  # total held after lifting
float64 terrain_lost_cm3            # terrain volume before minus after the scoop
float64 achieved_depth              # m, deepest tip below the entry surface while cutting
float64 max_force                   # N, largest contact force
float64 closed_angle_deg            # scoop angle reached when closing
