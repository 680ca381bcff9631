cmake_minimum_required(VERSION 3.12)
project(mecanum_base)

find_package(catkin REQUIRED COMPONENTS mecanum_common)

catkin_python_setup()

catkin_package()

# base_node is the deprecated name of base (kept for one release, README "Renamed executables").
mecanum_install_programs(nodes/base nodes/sim_base nodes/motor_driver nodes/base_node)
mecanum_install_share(config launch)
mecanum_add_tests()
