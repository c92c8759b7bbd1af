# The learner's greedy policy argmax_a Q(s, a) over the state grid (Bianchi et al. 2008, Table II), for
# visualisers and bags; published by the learner node every `greedy_policy_every` steps and after each episode.
# header.stamp: stamp of the last step it includes; header.frame_id: map.
std_msgs/Header header

string algorithm            # "q" or "haql"
uint32 session
uint32 episode              # 1-based episode the policy was taken in
uint32 step                 # steps of that episode done when it was taken

# State grid as haql_msgs/Heuristic: cell (i, j) spans x in [origin_x + j*cell_size, ...), row-major i*cols + j.
uint32 rows
uint32 cols
float32 cell_size
float32 origin_x
float32 origin_y
uint32 heading_sectors
float32 sector_offset       # start angle of heading sector 0, radians

# Per state (index cell * heading_sectors + sector): argmax_a Q(s, a) as an ExecuteAction code,
# 255 where every action of the state still has the same value (never updated).
uint8[] greedy_action
# Per cell: the direction (radians, map frame) the greedy policy drives from the cell: among the sectors whose
# greedy action is AHEAD (the sector's heading) or BACK (the opposite heading), the one with the highest
# max_a Q(s, a); NaN where no sector's greedy action translates.
float64[] direction
