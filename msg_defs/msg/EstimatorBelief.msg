# Gaussian belief of one recursive estimator.
std_msgs/Header header
string name                   # estimator name from the model configuration, e.g. "robot", "target"
string[] labels               # one label per state entry, e.g. ["theta", "d", "vx", "vy", "r"]
float64[] mean                # length n
float64[] covariance          # n*n, row-major
