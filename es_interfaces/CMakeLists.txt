cmake_minimum_required(VERSION 3.16)
project(es_interfaces NONE)
# C and C++ are enabled after the prefix is known, so that the same file serves
# `colcon build` (an ordinary ament workspace) and `pip install .` (scikit-build-core).
enable_language(C CXX)

if(DEFINED SKBUILD)
  # pip's isolated build: the ROS wheels installed the ament prefix into the target
  # environment (or the build environment). Ask Python where ament_cmake lives.
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/find_ros_prefix.py"
    OUTPUT_VARIABLE ES_ROS_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
    RESULT_VARIABLE ES_ROS_PREFIX_RC)
  if(NOT ES_ROS_PREFIX_RC EQUAL 0 OR ES_ROS_PREFIX STREQUAL "")
    message(FATAL_ERROR "es_interfaces: could not locate the ROS 2 prefix of the ros-jazzy-* wheels")
  endif()
  message(STATUS "es_interfaces: ROS 2 prefix ${ES_ROS_PREFIX}")
  list(PREPEND CMAKE_PREFIX_PATH "${ES_ROS_PREFIX}")
  set(ENV{AMENT_PREFIX_PATH} "${ES_ROS_PREFIX}")
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)

set(ES_INTERFACE_FILES
  "msg/Generation.msg"
  "msg/GenerationStats.msg"
  "msg/Policy.msg"
  "msg/EvaluatorStatus.msg"
  "msg/FinalTest.msg"
  "msg/RecorderAck.msg"
  "srv/RequestWork.srv"
  "srv/SubmitResults.srv"
  "srv/Evaluate.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${ES_INTERFACE_FILES}
  DEPENDENCIES builtin_interfaces
)

# Wheel defect (docs/toolchain.md): the generator_py targets exported by the ros wheels name
# the wheel build machine's /opt/python include directory, which does not exist here.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(_es_dirs DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_tgt IN LISTS _es_dirs)
  if(_tgt MATCHES "__rosidl_generator_py$")
    get_target_property(_inc ${_tgt} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc AND _inc MATCHES "/opt/python/")
      set_target_properties(${_tgt} PROPERTIES
        INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
    endif()
  endif()
endforeach()

if(DEFINED SKBUILD)
  # pip also installs what `ros2 run` looks up for the Python packages of the distribution:
  # the ament index marker, share/<pkg>/package.xml and lib/<pkg>/<executable>.
  set(_es_packaging "${CMAKE_CURRENT_SOURCE_DIR}/../packaging")
  file(STRINGS "${_es_packaging}/ros_executables.txt" _es_lines REGEX "^[a-z]")
  set(_es_pkgs "")
  foreach(_line IN LISTS _es_lines)
    string(REGEX REPLACE "[ \t]+" ";" _fields "${_line}")
    list(GET _fields 0 ES_PKG)
    list(GET _fields 1 ES_EXE)
    list(GET _fields 2 ES_MODULE)
    configure_file("${_es_packaging}/ros2_run_entry.sh.in"
      "${CMAKE_CURRENT_BINARY_DIR}/ros2_run/${ES_PKG}/${ES_EXE}" @ONLY)
    install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/ros2_run/${ES_PKG}/${ES_EXE}"
      DESTINATION lib/${ES_PKG})
    list(APPEND _es_pkgs ${ES_PKG})
  endforeach()
  list(REMOVE_DUPLICATES _es_pkgs)
  foreach(_pkg IN LISTS _es_pkgs)
    file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/ament_index/${_pkg}" "")
    install(FILES "${CMAKE_CURRENT_BINARY_DIR}/ament_index/${_pkg}"
      DESTINATION share/ament_index/resource_index/packages)
    install(FILES "${_es_packaging}/${_pkg}.package.xml"
      DESTINATION share/${_pkg} RENAME package.xml)
  endforeach()
  # What a shell with a ROS 2 distro sources to find the prefix (docs/toolchain.md): the
  # files find the prefix from their own location, like the launchers.
  install(FILES "${_es_packaging}/local_setup.sh" "${_es_packaging}/local_setup.bash"
    DESTINATION share/es_ros2)
  # Do not record pip's temporary build environment as a parent prefix.
  set(ENV{AMENT_PREFIX_PATH} "")
endif()
ament_export_dependencies(rosidl_default_runtime)
ament_package()
