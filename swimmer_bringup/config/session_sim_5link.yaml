# A 5-link pool session on simulated hardware: the paper's run theta_k = 0.48 sin(0.5 pi t + k phi), phi = -pi/4.
# Paths are relative to this file. `session` and pool.launch.py both read this description.
session:
  name: sim_5link
  robot: robot_5link.yaml
  servos: servos_5link.yaml
  mocap: mocap_5link.yaml
  hardware:
    kind: sim                  # sim: simulated transmitter, servos and pool in one process
    sim:                       # swimmer_driver doc/pool.md; every key overrides the preset's
      preset: perfect          # perfect: the model's own pool; lab: drag, walls, floating
                               # links, imperfect servos and mocap (ros_ws/swimmer demo --pool lab)
      pool_delta: 0.05         # the simulated water's added-mass factor
      natnet_version: "4.1"
      mocap_rate: 100.0        # [Hz]
      start_pose: [2.0, 0.755, 0.0]  # [m, m, rad] in the pool frame: the pool's centre
      # The rig as it really is (not what servos_5link.yaml tells the driver): each joint's
      # servo channel, centre [counts], scale [counts/rad], mounting sign and backlash [rad];
      # the receiver's bound RX number (null: never bound) and the module's telemetry. Here
      # the calibration file is exact; set errors here to test bring-up end to end.
      rig:
        servos:
          joint_1: {channel: 0, neutral: 1024.0, counts_per_rad: 587.0, sign: 1, backlash: 0.0}
          joint_2: {channel: 1, neutral: 1024.0, counts_per_rad: 587.0, sign: 1, backlash: 0.0}
          joint_3: {channel: 3, neutral: 1024.0, counts_per_rad: 587.0, sign: 1, backlash: 0.0}
          joint_4: {channel: 4, neutral: 1024.0, counts_per_rad: 587.0, sign: 1, backlash: 0.0}
        receiver: {rx_num: 0, telemetry: true}
  gait:
    family: travelling_wave
    amplitude: 0.48            # [rad]
    phase: -0.7853981634       # [rad], -pi/4
    frequency: 0.25            # [Hz]
    ramp_cycles: 1
    cycles: 10
  nodes:                       # parameters per node, on top of what the session derives
    gait_generator: {rate: 50.0}
    servo_driver: {frame_period: 0.011, watchdog_timeout: 0.5, arm_on_start: true}
    # The simulated markers are noise-free here: raw values. A causal 25-sample average (the
    # paper's, right for real noisy markers) shrinks the joint amplitudes of a 0.25-0.5 Hz
    # gait by 0.7-2.6 %, and the prediction from those angles by twice that.
    mocap_bridge: {smoothing_window: 1}
    model: {delta: 0.05}
  recording:
    enabled: true
    directory: runs            # relative to the working directory
    topics: []                 # empty: every topic in the graph
    split_size_mb: 0           # 0: one file
  ros:                         # the session's ROS graph
    namespace: swimmer_5link       # the robot's topics: /swimmer_5link/state, ... (the shipped layouts')
    domain_id: auto            # a free ROS_DOMAIN_ID, picked and printed by the runner
    allow_external_commands: false  # arm and set_gait from outside the session are refused
  foxglove:                    # the live view: a Foxglove WebSocket server of every topic
    enabled: false             # ros_ws/swimmer demo turns it on
    port: 8765                 # 0: any free port; a busy port falls back to a free one
