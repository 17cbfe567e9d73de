# tf2_msgs/msg/TFMessage for installs that lack tf2_msgs (the ros-jazzy-* PyPI wheels have
# none): the standard package name and field layout, so its type hash is the standard one and
# /tf interoperates with real tf2 nodes. Only TFMessage (what /tf and /tf_static carry). The
# Makefile builds it only where no tf2_msgs is installed; colcon on a real install never finds
# it (it does not look inside msg_defs, itself a package), so the system's always wins.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

include("${CMAKE_CURRENT_SOURCE_DIR}/../cmake/wheel_include_dirs.cmake")

# Marks this install as ours: `make` rebuilds it, and never replaces a tf2_msgs without it.
install(FILES "${CMAKE_CURRENT_SOURCE_DIR}/aicon_ros_fallback" DESTINATION share/${PROJECT_NAME})

ament_export_dependencies(rosidl_default_runtime)
ament_package()
