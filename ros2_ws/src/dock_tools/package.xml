<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dock_tools</name>
  <version>0.1.0</version>
  <description>The dock command line: runs the demo and the suite, records and replays bags (through dock_bag), evaluates, tunes, optimises, runs campaigns, writes reports and plots.</description>
  <maintainer email="dock@example.com">dock maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dock_common</exec_depend>
  <exec_depend>dock_bag</exec_depend>
  <exec_depend>dock_ros2cli</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>dock_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>dock_sim</exec_depend>
  <exec_depend>dock_controller</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
