<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>haql_localization</name>
  <version>0.1.0</version>
  <description>Monte Carlo localization (KLD-sampling particle filter, sonar beam model) core + nav2_amcl-style ROS 2 node.</description>
  <maintainer email="dev@haql.local">HAQL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>haql_core</exec_depend>
  <exec_depend>haql_ros</exec_depend>
  <exec_depend>haql_msgs</exec_depend>
  <exec_depend>haql_ros</exec_depend>
  <exec_depend>haql_sim</exec_depend>  <!-- haql-mcl-bench drives the simulator core -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
