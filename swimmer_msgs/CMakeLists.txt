cmake_minimum_required(VERSION 3.8)
project(swimmer_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Gait.msg"
  "msg/JointSetpoints.msg"
  "msg/LinkPose.msg"
  "msg/SwimmerState.msg"
  "msg/ModelPrediction.msg"
  "msg/CycleSummary.msg"
  "msg/ServoFrame.msg"
  "msg/GaitModulation.msg"
  "msg/SteeringStatus.msg"
  "srv/SetGait.srv"
  "srv/SetSteeringGoal.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
