"""Launch a pool session from its description, for labs with ROS 2 installed.

    ros2 launch swimmer_bringup pool.launch.py session:=session_real_3link.yaml \
        overrides:="gait.amplitude=0.6 nodes.model.delta=0.1"

The nodes and their parameters come from the same description the session runner reads
(swimmer_bringup.session.description). With hardware `sim`, the simulated hardware is
started too, on fixed loopback endpoints (SIM_SERIAL_TCP_PORT, SIM_NATNET_PORT), since a
launch file cannot wait for it to announce a pseudo-terminal. Every node runs under the
session's namespace (session.ros.namespace), in the launcher's ROS_DOMAIN_ID. Each launch
makes a new command key (owner-only, in a new temporary folder, by launch_plan): the gait
generator and the steering sign their commands with it, and the driver and the gait
generator take only what it signed, so nobody else on that domain commands the robot.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

from swimmer_bringup.session.description import launch_plan


def _nodes(context):
    share = Path(get_package_share_directory('swimmer_bringup')) / 'config'
    session_file = Path(LaunchConfiguration('session').perform(context))
    if not session_file.is_absolute():
        session_file = share / session_file
    overrides = LaunchConfiguration('overrides').perform(context).split()
    plan = launch_plan(session_file, overrides)
    actions = []
    if plan.hardware_command:
        executable = ExecutableInPackage('sim_hardware', 'swimmer_driver').perform(context)
        actions.append(ExecuteProcess(cmd=[executable, *plan.hardware_command], output='screen'))
    for spec in plan.nodes:
        actions.append(
            Node(
                package=spec.package,
                executable=spec.executable,
                name=spec.name,
                namespace=plan.namespace,
                parameters=[spec.parameters],
                output='screen',
            )
        )
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'session',
                default_value='session_sim_3link.yaml',
                description='session description (in share/config or a path)',
            ),
            DeclareLaunchArgument(
                'overrides', default_value='', description='space-separated key.sub=value overrides'
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
