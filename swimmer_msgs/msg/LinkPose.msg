# One link's planar pose in the pool frame (z up).
float64 x                 # [m]
float64 y                 # [m]
float64 yaw               # absolute link angle beta_k [rad]
bool valid                # false when the mocap lost this link in this frame
