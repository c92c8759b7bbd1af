# The standard tf2_msgs messages (geometry2, jazzy: TFMessage, TF2Error; not its FrameGraph service or
# LookupTransform action), for environments without a tf2_msgs package (the PyPI wheels have none).
# scripts/bootstrap.sh builds this package only when the ament index has no tf2_msgs outside this workspace;
# on a full ROS 2 install it writes COLCON_IGNORE here, so the install's own tf2_msgs is used (README, "TF").
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
