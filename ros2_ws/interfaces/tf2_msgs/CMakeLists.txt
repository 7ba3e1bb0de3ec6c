# tf2_msgs/TFMessage only, from its published definition: the type of /tf and /tf_static.
# Built by scripts/setup.sh only where no tf2_msgs is installed (the PyPI ROS wheels carry
# none); a full ROS 2 install keeps its own (the COLCON_IGNORE one folder up hides this copy
# from a plain `colcon build`).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
