cmake_minimum_required(VERSION 3.16)
project(aicon_msgs C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

file(GLOB _aicon_msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS
  "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT _aicon_msg_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_aicon_msg_files}
  DEPENDENCIES builtin_interfaces std_msgs
)

include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/wheel_include_dirs.cmake")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
