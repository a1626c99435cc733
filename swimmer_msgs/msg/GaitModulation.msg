# A change of the running 3-link harmonic gait for one cycle onwards (the steering node's).
# The gait generator applies it at the start of `cycle` and blends to it over that cycle
# (raised cosine: the joint angles and rates stay continuous); later cycles keep it until
# another modulation. Refused (logged, counted) when it is for a past or the current cycle,
# for another gait, not finite, or beyond the joint or rate limits in force.

std_msgs/Header header
string gait_id              # the gait it applies to (JointSetpoints.gait_id)
uint32 cycle                # first cycle with these parameters (JointSetpoints.cycle)
float64 amplitude           # eps [rad]
float64 phase               # phi [rad]; a reversed sign reverses the direction of travel
float64 offset              # gamma [rad] on both joints: bends the mean shape, turns
bool stop                   # ramp out to the neutral shape from this cycle instead
uint8[] tag                 # HMAC-SHA256 of the fields above under the session's command key
                            # (swimmer_model.trust); empty outside a session
