# What the steering node decided at one cycle boundary, from the measured pose there.

std_msgs/Header header      # stamp: the boundary (the setpoints' stamp of the cycle's start)
string gait_id
uint32 cycle                # the cycle starting at this boundary
uint32 target_cycle         # the cycle the decision is for (cycle + 1)
string goal                 # the goal in force, as its one-line YAML
string mode                 # heading, waypoint N, return, stay in pool, ... done; held
float64[] target            # the point (x, y) [m], heading [rad] or pose (x, y, beta) aimed at
geometry_msgs/Pose2D pose   # the measured base-link pose the decision used [m, m, rad]
bool held                   # no valid pose at this boundary: the gait was left as it was
float64 heading_error       # [rad]
float64 bias                # learned turn bias [rad/cycle]
float64 stride_scale        # learned measured/model stride ratio
float64 clearance           # predicted wall clearance of the footprint [m] (inf: no pool)
float64 amplitude           # the decided gait: eps [rad]
float64 phase               # phi [rad], signed by the direction of travel
float64 offset              # gamma [rad]
bool stop                   # the goal is reached: the gait ramps out
