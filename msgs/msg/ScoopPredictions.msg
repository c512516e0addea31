# The model's predictive distribution of scooped volume for every grid action
# of one observation, given the current support set.

std_msgs/Header header       # stamp of the observation the patches came from
uint64 observation_id
string episode_id             # the episode whose results form the support set
string model_id              # checkpoint identity (method + hash)
uint32 support_size          # scoop results the GP is conditioned on
float32[] mean               # cm^3, one per action, in ActionGrid index order
float32[] std                # cm^3, predictive standard deviation, same order
