std_msgs/Header header
CameraMeasurement[] measurements
