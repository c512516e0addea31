# A timed reference path of the scoop tip for one scoop, with the impedance
# the controller must track it with.

uint8 PHASE_APPROACH=0
uint8 PHASE_PENETRATE=1
uint8 PHASE_DRAG=2
uint8 PHASE_CLOSE=3
uint8 PHASE_LIFT=4
uint8 PHASE_RETREAT=5
uint8 PHASE_MEASURE=6

std_msgs/Header header                          # frame_id: frame of the poses
ScoopAction action                              # the action this path executes
geometry_msgs/Pose[] poses                      # scoop_tip reference poses
builtin_interfaces/Duration[] time_from_start   # one per pose, strictly increasing
uint8[] phase                                   # one per pose, PHASE_*
float64 linear_stiffness                        # N/m
float64 torsional_stiffness                     # N m/rad
