<?xml version="1.0"?>
<package format="3">
  <name>marvelmind_nav</name>
  <version>1.0.13</version>
  <description>
    Message definitions of the Marvelmind Indoor GPS ROS driver (upstream marvelmind_nav 1.0.13),
    reproduced byte for byte so that the upstream hedge_rcv_bin node, recorded bags and this
    workspace's nodes exchange messages with identical type names and md5sums. Only the messages
    are provided here; the C++ driver is not. When the upstream package is installed on the
    system the workspace set-up skips this copy so that it does not shadow the original.
  </description>
  <maintainer email="nav@mecanum-dcbf.invalid">Mecanum MPC-DCBF team</maintainer>
  <license>BSD</license>
  <url type="website">https://marvelmind.com</url>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>mecanum_common</build_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
