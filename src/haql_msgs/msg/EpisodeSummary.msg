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
geometry_msgs/Pose2D start_ground_truth  # true pose the episode started from (the reset; for the optimum V*, T*)
float64[4] goal_region                  # x_min, x_max, y_min, y_max (m) of the goal test; all 0 = unknown
