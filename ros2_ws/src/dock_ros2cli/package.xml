<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dock_ros2cli</name>
  <version>0.1.0</version>
  <description>The ros2 command of the pip install (which has no ros2cli): run, pkg, node, topic, service, param, interface and bag, with upstream's syntax and output shapes; upstream ros2cli where it is importable.</description>
  <maintainer email="dock@example.com">dock maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dock_common</exec_depend>
  <exec_depend>dock_bag</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
