# One object's visual measurement, robot body frame (REP-103: x forward, y left).
uint8 KIND_TARGET=0
uint8 KIND_OBSTACLE=1

std_msgs/Header header        # stamp = time of the measurement, frame_id = base_link
uint32 object_id              # 0 for the target; obstacles count from 0 within their kind
uint8 kind                    # KIND_TARGET or KIND_OBSTACLE
bool visible                  # false: the object is not seen (outside FOV, dropped); values are meaningless

float64 bearing               # theta, rad, counter-clockwise positive, 0 straight ahead, in (-pi, pi]
float64 visual_angle          # phi = 2 asin(r/d), rad
float64 bearing_rate          # d theta / dt, rad/s
float64 visual_angle_rate     # d phi / dt, rad/s

# Noise variances of the four channels (rad^2, rad^2/s^2). 0 or NaN: use the receiver's configured value.
float64 bearing_variance
float64 visual_angle_variance
float64 bearing_rate_variance
float64 visual_angle_rate_variance
