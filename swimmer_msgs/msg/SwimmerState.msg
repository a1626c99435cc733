# The swimmer as measured by motion capture, in the pool frame (z up).

std_msgs/Header header            # stamp: mocap frame time (receipt time mapped to ROS time)
uint64 frame_number               # mocap frame number from the tracker
bool valid                        # every link tracked in this frame
geometry_msgs/Pose2D body_pose    # base link centre and heading beta [m, m, rad]
geometry_msgs/Twist body_velocity # base link velocity in the body frame: linear.x/y [m/s], angular.z [rad/s]
string[] joint_names
float64[] joint_angles            # theta_j, principal value of the relative link yaw, [-pi, pi) [rad]
float64[] joint_rates             # [rad/s]
LinkPose[] links                  # per link, smoothed; tracked and mean_error: tracking quality
LinkPose[] links_raw              # per link, as received (no smoothing)
float64 latency                   # tracker-reported latency of this frame [s]
