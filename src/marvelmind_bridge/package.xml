<?xml version="1.0"?>
<package format="3">
  <name>marvelmind_bridge</name>
  <version>0.1.0</version>
  <description>
    Marvelmind Indoor GPS ingestion for navigation: validation of hedge_pos* messages (flags,
    NaN, arena, timestamps, outlier gating), an EKF for the robot pose with latency compensation,
    constant-velocity tracks of the other hedgehogs, a simulated Marvelmind driver for sim.launch,
    and a Python serial driver for the Marvelmind streaming protocol.
  </description>
  <maintainer email="nav@mecanum-dcbf.invalid">Mecanum MPC-DCBF team</maintainer>
  <license>BSD</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>mecanum_common</depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>marvelmind_nav</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <test_depend>tf2_msgs</test_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
