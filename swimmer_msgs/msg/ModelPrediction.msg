# Perfect-fluid prediction of the body pose next to the measured one.

std_msgs/Header header
uint32 cycle                      # gait cycle index this sample belongs to
float64 delta                     # added-mass factor used by the model
bool valid                        # false while mocap frames are invalid (prediction held)
geometry_msgs/Pose2D measured     # measured body pose [m, m, rad]
geometry_msgs/Pose2D predicted    # prediction re-anchored at the start of each cycle
geometry_msgs/Pose2D error        # predicted - measured (yaw wrapped to [-pi, pi))
geometry_msgs/Pose2D predicted_open_loop  # prediction from the trial's start, never re-anchored
bool predicted_valid              # false before the first valid state and from a mocap gap too long to bridge to the next cycle (predicted NaN)
builtin_interfaces/Time open_loop_anchor  # when predicted_open_loop was last anchored at the measured pose (the start, or after a gap too long to bridge)
