# E5: camera-like measurement of one object: image bearings of its two edges, robot body frame.
# right_edge = theta - phi/2, left_edge = theta + phi/2 (rad, counter-clockwise positive).
std_msgs/Header header
uint32 object_id
uint8 kind                    # VisualMeasurement.KIND_TARGET or KIND_OBSTACLE
bool visible

float64 right_edge            # rad
float64 left_edge             # rad
float64 right_edge_rate       # rad/s
float64 left_edge_rate        # rad/s

float64 edge_variance         # rad^2, both edges; 0 or NaN: use the receiver's configured value
float64 edge_rate_variance    # rad^2/s^2
