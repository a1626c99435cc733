# One link's planar pose in the pool frame (z up).
float64 x                 # [m]
float64 y                 # [m]
float64 yaw               # absolute link angle beta_k [rad]
bool valid                # false when the mocap lost this link in this frame
bool tracked              # the tracker reported the rigid body tracked (valid is also false
                          # when the bridge refused an implausible yaw jump in this frame)
float64 mean_error        # the tracker's mean marker error of the rigid body this frame [m];
                          # NaN when not reported (untracked, or an input without it)
