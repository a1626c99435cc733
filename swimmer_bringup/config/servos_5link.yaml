# Servo calibration of the 5-link prototype (robot_5link.yaml): Hitec HS-5685MH servos on an
# OrangeRx R615X DSM receiver (6 outputs), driven through a MULTI module (DSM, protocol 6).
#
# channel: 0-based MULTI serial channel (0 = CH1). With the module's default AETR order that is
#   aileron 0, elevator 1, rudder 3, gear 4; throttle (2) is skipped because DSM receivers give
#   the throttle port a failsafe position of its own.
# neutral: channel value at 0 rad; 1024 (0 %) nominally, trim per servo on the bench.
# counts_per_rad: signed; a servo mounted mirrored gets a negative value. Check on the bench
#   that a positive angle bends link j+1 counter-clockwise from link j (theta_j of swimmer_model/doc/model.md).
#   Same servos and travel setting as the 3-link prototype (see servos_3link.yaml): +/-80 deg
#   over the +/-100 % range 204..1843, 587 counts/rad. The +/-1.0 rad joint limits map to
#   1024 -/+ 587 = 437..1611.
# bandwidth [Hz]: the session check keeps gaits at or below half of it.
# lower, upper [rad], max_rate [rad/s]: as in robot_5link.yaml (HS-5685MH: about 0.17 s per
#   60 deg, 6.2 rad/s).
servo_calibration:
  servo: Hitec HS-5685MH
  bandwidth: 4.0               # [Hz] small-signal bandwidth (assumed; measure it on the bench)
  joints:
    - {name: joint_1, channel: 0, neutral: 1024, counts_per_rad: 587.0, lower: -1.0, upper: 1.0, max_rate: 6.0}
    - {name: joint_2, channel: 1, neutral: 1024, counts_per_rad: 587.0, lower: -1.0, upper: 1.0, max_rate: 6.0}
    - {name: joint_3, channel: 3, neutral: 1024, counts_per_rad: 587.0, lower: -1.0, upper: 1.0, max_rate: 6.0}
    - {name: joint_4, channel: 4, neutral: 1024, counts_per_rad: 587.0, lower: -1.0, upper: 1.0, max_rate: 6.0}
