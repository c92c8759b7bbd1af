# End of one learning episode.
# header.stamp: simulated time at the end of the episode.
std_msgs/Header header

string algorithm            # "q" or "haql"
uint32 session
uint32 episode              # 1-based
uint32 steps                # actions executed in the episode
float64 total_reward
bool reached_goal           # the localization estimate entered the goal region
bool truncated              # the episode hit the step cap before reaching the goal
bool heuristic_active       # the heuristic was in use during this episode
bool ground_truth_in_goal   # the true pose was inside the goal region when the episode ended
float64 wall_seconds        # wall-clock duration of the episode
