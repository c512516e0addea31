# Where an adaptive-scooping episode stands.

uint8 STATE_IDLE=0
uint8 STATE_CAPTURING=1
uint8 STATE_PREDICTING=2
uint8 STATE_PLANNING=3
uint8 STATE_EXECUTING=4
uint8 STATE_MEASURING=5
uint8 STATE_SUCCEEDED=6
uint8 STATE_FAILED=7

std_msgs/Header header
string episode_id
uint8 state                  # STATE_*
uint32 attempt               # attempts made so far
uint32 max_attempts
float64 threshold_cm3        # success threshold B
float64 best_volume_cm3      # largest volume so far
string message
