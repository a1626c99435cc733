# A 3-link pool session on the real robot in the pool: the paper's run eps = 0.78 rad, phi = 0.25 rad.
# Paths are relative to this file. `session` and pool.launch.py both read this description.
session:
  name: real_3link
  robot: robot_3link.yaml
  servos: servos_3link.yaml
  mocap: mocap_3link.yaml
  hardware:
    kind: real
    serial_port: /dev/ttyUSB0  # the multiprotocol module's USB serial adapter (any pyserial URL)
    natnet_server: motive-pc.local  # the Motive PC (host name or address)
    natnet_local: 0.0.0.0      # interface to receive on
    natnet_multicast: 239.255.42.99  # empty for unicast
    natnet_command_port: 1510
    natnet_data_port: 1511
  gait:
    family: harmonic_3link
    amplitude: 0.78            # [rad]
    phase: 0.25                # [rad]
    offset: 0.0                # [rad]
    frequency: 0.25            # [Hz]
    ramp_cycles: 1
    cycles: 0                # until stopped
  nodes:                       # parameters per node, on top of what the session derives
    gait_generator: {rate: 50.0}
    servo_driver: {frame_period: 0.011, watchdog_timeout: 0.5, arm_on_start: false}
    mocap_bridge: {smoothing_window: 25}
    model: {delta: 0.05}
  preflight:                   # checked before any node starts (swimmer_bringup.preflight)
    run_first: true
    natnet_version: "4.1"      # what Motive streams
    mocap_rate: 100.0          # [Hz]
    wall_margin: 0.10          # [m] to the walls of mocap.pool
  recording:
    enabled: true
    directory: runs            # relative to the working directory
    topics: []                 # empty: every topic in the graph
    split_size_mb: 0           # 0: one file
  ros:                         # the session's ROS graph
    namespace: swimmer             # the robot's topics: /swimmer/state, ... (the shipped layouts')
    # domain_id: 7             # 0..101; without it the session takes ROS_DOMAIN_ID
    allow_external_commands: true  # the lab console arms (the driver starts disarmed)
  foxglove:                    # the live view: a Foxglove WebSocket server of every topic
    enabled: false             # ros_ws/swimmer demo turns it on
    port: 8765                 # 0: any free port; a busy port falls back to a free one
