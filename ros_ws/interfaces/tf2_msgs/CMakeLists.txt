# tf2_msgs/msg/TFMessage built from its definition, for environments without tf2_msgs (the
# ROS 2 Jazzy wheels on PyPI ship geometry_msgs but not geometry2). With /opt/ros/jazzy the
# system's tf2_msgs is used and this package is not built (see ros_ws/swimmer).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
