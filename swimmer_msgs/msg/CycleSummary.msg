# Net motion over one gait cycle, in the body frame at the cycle's start.
# The cycle runs between two cycle starts of the gait generator (from its setpoints' phases);
# the measured poses there are interpolated between valid mocap samples.

uint32 cycle
builtin_interfaces/Time start
builtin_interfaces/Time end
Gait gait                         # the gait as its setpoints carried it
string gait_id
float64 delta                     # added-mass factor of the prediction
float64 measured_dx               # [m]
float64 measured_dy               # [m]
float64 measured_dyaw             # [rad]
float64 predicted_dx              # [m]
float64 predicted_dy              # [m]
float64 predicted_dyaw            # [rad]
uint32 samples                    # mocap states received in the cycle
uint32 invalid_samples            # of which invalid (not integrated)
uint32 expected_samples           # at the nominal mocap rate over the cycle
uint32 lost_samples               # expected but never received (not in samples)
float64 longest_gap               # [s] longest time without a valid sample, boundaries included
bool usable                       # steady full-amplitude gait, mocap and prediction valid: in statistics
string excluded                   # why it is not usable ('' when usable), e.g. "ramp in"
bool prediction_valid             # false after a mocap gap too long to bridge (predicted_* NaN)
