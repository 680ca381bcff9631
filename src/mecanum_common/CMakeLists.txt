cmake_minimum_required(VERSION 3.12)
project(mecanum_common)

find_package(catkin REQUIRED)

catkin_python_setup()

# The workspace's CMake conventions (install and test macros) for every package of the stack.
catkin_package(CFG_EXTRAS mecanum_common-extras.cmake)
include(${PROJECT_SOURCE_DIR}/cmake/mecanum_common-extras.cmake)

mecanum_add_tests()
