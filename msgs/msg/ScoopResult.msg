# The outcome of one executed (or refused) scoop.

uint8 STATUS_SUCCEEDED=0            # executed and measured
uint8 STATUS_JAMMED=1               # stopped by force or lag limits
uint8 STATUS_UNREACHABLE=2          # no feasible joint path
uint8 STATUS_TIMEOUT=3
uint8 STATUS_ABORTED=4              # cancelled, stale joint states, safety stop
uint8 STATUS_MEASUREMENT_FAILED=5

std_msgs/Header header
string episode_id
uint32 attempt                      # 1-based within the episode
uint64 observation_id               # the observation the action was chosen on
ScoopAction action
float64 predicted_mean_cm3          # the model's prediction when it was chosen
float64 predicted_std_cm3
float64 volume_cm3                  # measured scooped volume
uint8 status                        # STATUS_*
string reason                       # human-readable detail, empty on success
