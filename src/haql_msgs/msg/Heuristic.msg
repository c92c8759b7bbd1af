# The heuristic policy pi^H built by Heuristic Backpropagation over a map sketch
# (Bianchi et al. 2008, Sec. 4.2), on a grid of cells in the map frame.
# header.stamp: when the heuristic was built; header.frame_id: map.
std_msgs/Header header

# Grid geometry: cell (i, j) spans x in [origin_x + j*cell_size, origin_x + (j+1)*cell_size), same for y with i.
uint32 rows
uint32 cols
float32 cell_size        # metres
float32 origin_x         # metres
float32 origin_y         # metres

# Per cell (row-major, index i*cols + j): direction the robot should drive, radians in the map frame
# (0 = +x, pi/2 = +y), NaN where no heuristic is defined (cell not in the sketch or not reached).
float64[] direction       # float64: pi must stay pi (the turn rule compares it with the sector centres)
# Per cell: Heuristic Backpropagation iteration at which the cell was reached (0 = goal cell), -1 if never.
int32[] iteration
# Per cell: 1 if the cell belongs to the thresholded map sketch, else 0.
uint8[] sketch

# eta of Eq. (11)/(12): the margin added to the heuristic action.
float32 eta
# Goal cells the propagation started from (row-major indices).
uint32[] goal_cells
