# Joint references from the gait generator, one message per generator tick.
# Angles follow the chain convention of the model: theta_j = beta_{j+1} - beta_j.

std_msgs/Header header      # stamp: ROS time the setpoint is for
string[] name               # joint names, e.g. joint_1 .. joint_{N-1}
float64[] position          # joint angles [rad]
float64[] velocity          # joint rates [rad/s]
float64 phase               # gait phase in [0, 2*pi) [rad]
uint32 cycle                # gait cycle index, 0 for the first cycle
string gait_id              # identifies the active gait (changes on every set_gait)
uint8 state                 # one of the STATE_ constants below
uint8 STATE_IDLE = 0        # at the neutral shape, no gait running
uint8 STATE_RAMP_IN = 1     # amplitude ramping in
uint8 STATE_RUNNING = 2     # full amplitude
uint8 STATE_RAMP_OUT = 3    # amplitude ramping out towards the neutral shape
uint8 STATE_PAUSED = 4      # shape held, phase frozen
Gait gait                   # the active gait's parameters (family 0 and amplitude 0 when idle)
uint8[] tag                 # HMAC-SHA256 of the fields that move the servos under the session's
                            # command key (swimmer_model.trust); empty outside a session
