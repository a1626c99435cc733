"""Every topic and service name of the stack, relative to the robot's namespace.

Nodes create their endpoints with these names, so `--ros-args -r __ns:=/<namespace>` puts a
whole robot under its own namespace (the session runner and pool.launch.py do that): the
session's nodes then talk as /<namespace>/joint_setpoints and so on, and several robots
share one graph without hearing each other. /diagnostics stays global, as ROS tools expect;
each status names its node fully instead. Pure: no rclpy.
"""

JOINT_SETPOINTS = 'joint_setpoints'  # swimmer_msgs/JointSetpoints, gait_generator -> driver
SERVO_FRAMES = 'servo_frames'  # swimmer_msgs/ServoFrame, what the driver wrote to the port
STATE = 'state'  # swimmer_msgs/SwimmerState, the measured swimmer
JOINT_STATES = 'joint_states'  # sensor_msgs/JointState, the measured joint angles
LINK_POSE = 'links/{name}'  # geometry_msgs/PoseStamped per link, {name} = the link's name
PREDICTION = 'prediction'  # swimmer_msgs/ModelPrediction
CYCLES = 'cycles'  # swimmer_msgs/CycleSummary, one per completed gait cycle
OUTLINES = 'outlines'  # visualization_msgs/MarkerArray
SET_GAIT = 'set_gait'  # swimmer_msgs/SetGait service of the gait generator
GAIT_MODULATION = 'gait_modulation'  # swimmer_msgs/GaitModulation, steering -> gait_generator
STEERING = 'steering'  # swimmer_msgs/SteeringStatus, the steering node's decision per cycle
SET_STEERING_GOAL = 'set_steering_goal'  # swimmer_msgs/SetSteeringGoal service of steering
ARM = 'arm'  # std_srvs/SetBool service of the servo driver
BIND = 'bind'  # std_srvs/Trigger service of the servo driver: bind the receiver
DIAGNOSTICS = '/diagnostics'  # global, by ROS convention


def resolve(name: str, namespace: str) -> str:
    """The absolute name of a relative `name` under `namespace` ('/swimmer', 'swimmer' or
    '/' all work): resolve('state', '/sim_3link') == '/sim_3link/state'."""
    if name.startswith('/'):
        return name
    return f'/{namespace.strip("/")}/{name}'.replace('//', '/')


def status_name(namespace: str, node: str, what: str = '') -> str:
    """A /diagnostics status name with the node's full name: '/sim_3link/servo_driver: MULTI
    link'; `what` names the part of the node the status is about."""
    full = resolve(node, namespace)
    return f'{full}: {what}' if what else full
