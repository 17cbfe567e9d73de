# Included after rosidl_generate_interfaces by our interface packages (aicon_msgs, and the
# tf2_msgs fallback built where the system has none).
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

