<?xml version="1.0"?>
<package format="3">
  <name>mecanum_common</name>
  <version>0.1.0</version>
  <description>
    What every package of the Mecanum MPC-DCBF stack shares: the node-settings pattern (one
    dataclass per node with type, unit and range per parameter, defaults from the package's config
    YAML, unknown keys rejected, one error type and exit code), angle and pose conversions, and
    the rospy helpers that read settings, publish diagnostics through diagnostic_updater and run
    guarded timers.
  </description>
  <maintainer email="nav@mecanum-dcbf.invalid">Mecanum MPC-DCBF team</maintainer>
  <license>BSD</license>

  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rospkg</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
</package>
