<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>haql_ros</name>
  <version>0.1.0</version>
  <description>Shared ROS 2 plumbing of the HAQL stack: the node main() pattern, fast service calls, QoS and readiness helpers, per-run domain ids, the ros2-run-style resolver and the MCAP (ROS 2 profile) recorder.</description>
  <maintainer email="dev@haql.local">HAQL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>haql_core</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>  <!-- PyPI foxglove-sdk, pinned in requirements.txt -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>haql_msgs</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
