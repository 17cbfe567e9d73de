std_msgs/Header header
EstimatorBelief[] beliefs
