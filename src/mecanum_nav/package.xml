<?xml version="1.0"?>
<package format="3">
  <name>mecanum_nav</name>
  <version>0.1.0</version>
  <description>
    Model Predictive Control with discrete-time Control Barrier Functions (MPC-DCBF) for a
    holonomic Mecanum robot: the ROS-free controller core (numpy + CasADi), the obstacle tracker
    and controller nodes, the paper's scenarios, an offline closed-loop simulator with reports,
    and a benchmark of the solver back-ends.
  </description>
  <maintainer email="nav@mecanum-dcbf.invalid">Mecanum MPC-DCBF team</maintainer>
  <license>BSD</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>mecanum_common</depend>
  <!-- the robot description (mecanum_base config/robot.yaml, mecanum_base.robot) -->
  <exec_depend>mecanum_base</exec_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>dynamic_reconfigure</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>marvelmind_nav</exec_depend>
  <exec_depend>marvelmind_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- casadi comes from PyPI (no rosdep key); the workspace set-up installs it. -->
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
