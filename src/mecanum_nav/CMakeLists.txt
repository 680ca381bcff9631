cmake_minimum_required(VERSION 3.12)
project(mecanum_nav)

find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs
  dynamic_reconfigure)

catkin_python_setup()

add_message_files(
  FILES
  Obstacle.msg
  ObstacleArray.msg
  ControllerStatus.msg
)

generate_messages(DEPENDENCIES std_msgs geometry_msgs)

# Live tuning of mpc_dcbf_node (gamma, d_safe, weights, speed limits).
generate_dynamic_reconfigure_options(cfg/MpcDcbf.cfg)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs dynamic_reconfigure)

# Every executable in nodes/ and scripts/ gets a devel/install wrapper.
file(GLOB _node_programs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/nodes/*)
file(GLOB _script_programs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scripts/*)
list(FILTER _node_programs EXCLUDE REGEX "(\\.pyc|__pycache__|\\.md)$")
list(FILTER _script_programs EXCLUDE REGEX "(\\.pyc|__pycache__|\\.md)$")
if(_node_programs OR _script_programs)
  catkin_install_python(PROGRAMS ${_node_programs} ${_script_programs}
    DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endif()

foreach(_dir config scenarios campaigns launch)
  if(EXISTS ${PROJECT_SOURCE_DIR}/${_dir})
    install(DIRECTORY ${_dir} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  endif()
endforeach()
