# Servo calibration of the 3-link prototype (robot_3link.yaml): Hitec HS-5685MH servos on an
# OrangeRx R615X DSM receiver, driven through a MULTI module (DSM, protocol 6).
#
# channel: 0-based MULTI serial channel (0 = CH1). The module's default channel order is AETR,
#   so 0 and 1 are aileron and elevator; throttle (2) is avoided because DSM receivers give the
#   throttle port a failsafe position of its own.
# neutral: channel value at 0 rad; 1024 (0 %) nominally, trim per servo on the bench.
# counts_per_rad: signed; a servo mounted mirrored gets a negative value. Check on the bench
#   that a positive angle bends link j+1 counter-clockwise from link j (theta_j of swimmer_model/doc/model.md).
#   The MULTI range 204..1843 (-100..+100 %) is 1100..1900 us at the receiver. Out of the box
#   an HS-5685MH turns roughly 0.1 deg/us (assumed, check the datasheet), i.e. about +/-40 deg
#   over that range, less than the +/-1.2 rad (+/-69 deg) joints need. The servo is
#   programmable; we assume its travel widened to +/-80 deg (1.396 rad) over +/-100 %:
#   819.5 counts / 1.396 rad = 587 counts/rad. The joint limits then map to
#   1024 -/+ 704 = 320..1728, inside 204..1843 with margin. Measure it on the bench.
# bandwidth [Hz]: the session check keeps gaits at or below half of it.
# lower, upper [rad], max_rate [rad/s]: as in robot_3link.yaml. The HS-5685MH does about
#   0.17 s per 60 deg (6.2 rad/s), so 6.0 rad/s stays within what the servo can follow.
servo_calibration:
  servo: Hitec HS-5685MH
  bandwidth: 4.0               # [Hz] small-signal bandwidth (assumed; measure it on the bench)
  joints:
    - {name: joint_1, channel: 0, neutral: 1024, counts_per_rad: 587.0, lower: -1.2, upper: 1.2, max_rate: 6.0}
    - {name: joint_2, channel: 1, neutral: 1024, counts_per_rad: 587.0, lower: -1.2, upper: 1.2, max_rate: 6.0}
