# Net motion over one gait cycle, in the body frame at the cycle's start.

uint32 cycle
builtin_interfaces/Time start
builtin_interfaces/Time end
Gait gait
string gait_id
float64 delta                     # added-mass factor of the prediction
float64 measured_dx               # [m]
float64 measured_dy               # [m]
float64 measured_dyaw             # [rad]
float64 predicted_dx              # [m]
float64 predicted_dy              # [m]
float64 predicted_dyaw            # [rad]
uint32 samples                    # mocap samples in the cycle
uint32 invalid_samples            # of which invalid (not integrated)
