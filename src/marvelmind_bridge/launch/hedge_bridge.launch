<launch>
  <!-- hedge_bridge: Marvelmind fixes + /odom -> /robot/odometry, /robot/pose, tf map->odom,
       /hedgehogs/odometry. Include from sim.launch / robot.launch.
       Args:
         config       parameter file (every parameter documented in README.md)
         initial_yaw  rad, heading used until motion makes it observable (single hedgehog): the
                      scenario's start heading in simulation; on the robot, the heading the robot
                      is placed with (or 0 and drive a few decimetres before relying on yaw)
         latency_s    s, fix latency to compensate (sim: sim_hedgehogs' latency_s)
         driver_ns    namespace of the driver topics (hedge_pos_ang, ...), "" = global
         output       screen | log -->
  <arg name="config" default="$(find marvelmind_bridge)/config/bridge.yaml"/>
  <arg name="initial_yaw" default="0.0"/>
  <arg name="latency_s" default="0.05"/>
  <arg name="driver_ns" default=""/>
  <arg name="output" default="log"/>
  <node pkg="marvelmind_bridge" type="hedge_bridge" name="hedge_bridge" output="$(arg output)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="initial_yaw" value="$(arg initial_yaw)"/>
    <param name="latency_s" value="$(arg latency_s)"/>
    <remap from="hedge_pos_ang" to="$(arg driver_ns)/hedge_pos_ang" if="$(eval driver_ns != '')"/>
    <remap from="hedge_pos_a" to="$(arg driver_ns)/hedge_pos_a" if="$(eval driver_ns != '')"/>
    <remap from="hedge_pos" to="$(arg driver_ns)/hedge_pos" if="$(eval driver_ns != '')"/>
    <remap from="hedge_imu_fusion" to="$(arg driver_ns)/hedge_imu_fusion" if="$(eval driver_ns != '')"/>
  </node>
</launch>
