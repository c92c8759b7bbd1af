# One learning step of the learner node (Bianchi et al. 2008, Table II): enough to rebuild the analysis from a bag.
# header.stamp: stamp of the sensor data / pose estimate the next state was computed from.
std_msgs/Header header

string algorithm            # "q" (Q-learning) or "haql"
uint32 session              # session (training run) index
uint32 episode              # episode number, 1-based
uint32 step                 # step number within the episode, 1-based
uint32 state                # discrete state index before the action
uint8 action                # haql_msgs/ExecuteAction action code
uint32 next_state           # discrete state index after the action
float32 reward
bool heuristic_active       # the heuristic H was in use for this selection (Eq. 10)
bool heuristic_action       # the chosen action equals pi^H(state)
bool exploratory            # the action was the random one of the epsilon-greedy rule
bool bumped                 # the simulator reported a collision during the action
geometry_msgs/Pose2D estimate      # localization estimate after the action (map frame, m, rad)
geometry_msgs/Pose2D ground_truth  # true pose after the action (analysis only; never used by the learner)
