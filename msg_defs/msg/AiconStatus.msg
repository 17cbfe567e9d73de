# What one AICON control step did and why.
std_msgs/Header header
string model                   # model configuration name
float64 goal                   # goal value after the look-ahead step
string[] goal_term_names
float64[] goal_terms           # same length as goal_term_names; they sum to goal
string[] action_labels         # e.g. ["vx", "vy", "wz"]
float64[] action               # the command issued (after limits)
float64[] action_gradient      # d goal / d action, same length as action
string[] contribution_names    # one per regularity (interconnection) examined
float64[] contributions        # len(contribution_names) * len(action), row-major; empty when disabled
float64 step_time              # wall-clock seconds the core step took
