cmake_minimum_required(VERSION 3.12)
project(marvelmind_bridge)

find_package(catkin REQUIRED COMPONENTS mecanum_common)

catkin_python_setup()

catkin_package()

mecanum_install_programs(nodes/hedge_bridge nodes/hedge_serial nodes/sim_hedgehogs
  scripts/fake_hedgehog)
mecanum_install_share(config launch)
mecanum_add_tests()
