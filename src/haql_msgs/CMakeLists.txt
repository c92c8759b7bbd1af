cmake_minimum_required(VERSION 3.8)
project(haql_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SonarArray.msg"
  "msg/Heuristic.msg"
  "msg/LearningStep.msg"
  "msg/EpisodeSummary.msg"
  "msg/GreedyPolicy.msg"
  "srv/ExecuteAction.srv"
  "srv/ResetRobot.srv"
  "srv/BuildHeuristic.srv"
  "srv/QueryHeuristic.srv"
  "srv/SetInitialPose.srv"
  "srv/AddRobot.srv"
  "srv/RemoveRobot.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
