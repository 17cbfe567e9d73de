# E2: differential-drive command: linear velocity of each wheel's contact point, m/s.
std_msgs/Header header        # frame_id = base_link
float64 left_velocity
float64 right_velocity
