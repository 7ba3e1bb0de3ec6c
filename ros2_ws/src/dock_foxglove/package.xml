<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dock_foxglove</name>
  <version>0.1.0</version>
  <description>A Foxglove WebSocket bridge: the live ROS 2 graph of the dock suite in the Foxglove app (ros2msg schemas, CDR messages).</description>
  <maintainer email="dock@example.com">dock maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dock_common</exec_depend>
  <exec_depend>dock_bag</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-websockets</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
