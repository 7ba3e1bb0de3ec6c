<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dock_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible bags (MCAP storage) without rosbag2: the pure-Python library (message schemas, writer, reader, repair) and, beside it, the recorder and player nodes.</description>
  <maintainer email="dock@example.com">dock maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dock_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
