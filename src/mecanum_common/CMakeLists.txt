cmake_minimum_required(VERSION 3.12)
project(mecanum_common)

find_package(catkin REQUIRED)

catkin_python_setup()

catkin_package()
