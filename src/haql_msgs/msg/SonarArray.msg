# One reading of a ring of sonars (the 8 front sonars of a Pioneer 2DX), all taken at one instant.
# header.stamp: simulated time of the reading (equals the stamp returned by execute_action).
# header.frame_id: the robot frame the beam angles are expressed in (base_link).
std_msgs/Header header

# Measured range of each beam, metres, in [min_range, max_range]; max_range means "no echo".
float32[] ranges
# Direction of each beam axis in the robot frame, radians, counter-clockwise from the robot's +x (forward).
float32[] beam_angles
# Position of each transducer in the robot frame (header.frame_id), metres; ranges are measured from there.
# Empty when unknown (consumers then use their own configuration).
float32[] mount_x
float32[] mount_y
# Full opening angle of every beam cone, radians.
float32 cone_width
# Shortest and longest measurable range, metres.
float32 min_range
float32 max_range
