<?xml version="1.0"?>
<package format="3">
  <name>mecanum_base</name>
  <version>0.1.0</version>
  <description>
    Four-Mecanum-wheel base: inverse and forward kinematics with direction-preserving wheel
    saturation (ROS-free), the base node (/cmd_vel to /wheel_cmd with a command watchdog, wheel
    odometry), the simulated base used by sim.launch, and the serial motor-board driver.
  </description>
  <maintainer email="nav@mecanum-dcbf.invalid">Mecanum MPC-DCBF team</maintainer>
  <license>BSD</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>mecanum_common</depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
