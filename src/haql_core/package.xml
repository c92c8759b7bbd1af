<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>haql_core</name>
  <version>0.1.0</version>
  <description>ROS-free core of HAQL: grid worlds, Q-learning, HAL/HAQL, Structure from Exploration, Heuristic Backpropagation, dynamic programming, experiments (Bianchi et al. 2008).</description>
  <maintainer email="dev@haql.local">HAQL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
