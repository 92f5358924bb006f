cmake_minimum_required(VERSION 3.16)
project(rtht_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# Work-around for the ROS 2 wheels on PyPI: their exported Python typesupport
# targets list the wheel build host's /opt/python/... include directory, which
# does not exist here and makes CMake's generate step fail. Drop those entries
# and use this machine's Python headers instead. On a normal ROS install no
# entry matches and this block changes nothing.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
foreach(_dep builtin_interfaces std_msgs)
  set(_target "${_dep}::${_dep}__rosidl_generator_py")
  if(TARGET ${_target})
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      list(FILTER _dirs EXCLUDE REGEX "^/opt/python/")
      list(APPEND _dirs ${Python3_INCLUDE_DIRS})
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dirs}")
    endif()
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/DisplacementDemand.msg"
  "msg/ActuatorCommand.msg"
  "msg/PhysicalFeedback.msg"
  "msg/NumericalState.msg"
  "msg/PassivityDamping.msg"
  "msg/Energy.msg"
  "msg/TestStatus.msg"
  "msg/Timing.msg"
  "msg/LinkEvent.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
