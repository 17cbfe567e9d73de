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

# The ros-jazzy-* PyPI wheels export CMake targets whose include dirs name the machine that
# built them (/opt/python/cp311-cp311/include/python3.11 and its numpy include), so CMake
# refuses to generate. Point such missing dirs at the Python/NumPy found here. Paths that exist
# are left alone, which makes this a no-op on a real ROS install.
get_property(_aicon_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _aicon_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  foreach(_dir IN LISTS _dirs)
    if(NOT _dir MATCHES "^\\$<" AND NOT EXISTS "${_dir}" AND NOT Python3_NumPy_INCLUDE_DIRS)
      find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
    endif()
  endforeach()
  set(_fixed "")
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
      list(APPEND _fixed "${_dir}")
    elseif(_dir MATCHES "numpy" AND Python3_NumPy_INCLUDE_DIRS)
      list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
      set(_changed TRUE)
    elseif(_dir MATCHES "include/python3" AND Python3_INCLUDE_DIRS)
      list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      set(_changed TRUE)
    else()
      # Any other missing dir would only make CMake fail; dropping it loses nothing.
      set(_changed TRUE)
    endif()
  endforeach()
  if(_changed)
    list(REMOVE_DUPLICATES _fixed)
    message(STATUS "aicon_msgs: fixed include dirs of imported target ${_target}")
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
