cmake_minimum_required(VERSION 3.12)
project(mecanum_nav)

find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs
  dynamic_reconfigure mecanum_common)

catkin_python_setup()

add_message_files(
  FILES
  Obstacle.msg
  ObstacleArray.msg
  ControllerStatus.msg
  FleetPlan.msg
)

generate_messages(DEPENDENCIES std_msgs geometry_msgs)

# Live tuning of mpc_dcbf (gamma, d_safe, weights, speed limits).
generate_dynamic_reconfigure_options(cfg/MpcDcbf.cfg)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs dynamic_reconfigure)

# mpc_dcbf_node is the deprecated name of mpc_dcbf (kept for one release, README "Renamed
# executables").
mecanum_install_programs(nodes/mpc_dcbf nodes/obstacle_tracker nodes/sim_obstacles
  nodes/mission_monitor nodes/mpc_dcbf_node nodes/fleet_launcher scripts/bench scripts/campaign
  scripts/scenario_value scripts/simulate)
mecanum_install_share(config scenarios campaigns)
mecanum_add_tests()
