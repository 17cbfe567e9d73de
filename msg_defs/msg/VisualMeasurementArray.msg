# All objects measured at one instant.
std_msgs/Header header
VisualMeasurement[] measurements
