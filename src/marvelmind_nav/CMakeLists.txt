cmake_minimum_required(VERSION 3.12)
project(marvelmind_nav)

# mecanum_common only for the workspace's test macro: the messages themselves depend on nothing.
find_package(catkin REQUIRED COMPONENTS message_generation mecanum_common)

add_message_files(
  FILES
  hedge_pos.msg
  hedge_pos_a.msg
  hedge_pos_ang.msg
  beacon_pos_a.msg
  hedge_imu_raw.msg
  hedge_imu_fusion.msg
  beacon_distance.msg
  hedge_telemetry.msg
  hedge_quality.msg
  marvelmind_waypoint.msg
)

generate_messages()

catkin_package(CATKIN_DEPENDS message_runtime)

mecanum_add_tests()
