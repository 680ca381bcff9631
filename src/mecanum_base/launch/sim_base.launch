<!-- sim_base: simulated wheels and ground truth; owns /clock when publish_clock is true.
     The including launch file must set /use_sim_time true (before any node starts) for the
     other nodes to follow the simulated clock. Included by sim.launch. -->
<launch>
  <arg name="base_config" default="$(find mecanum_base)/config/base.yaml" doc="base_node parameters, accepted and ignored (the geometry is config/robot.yaml; geometry keys set here override it)"/>
  <arg name="sim_config" default="$(find mecanum_base)/config/sim_base.yaml" doc="wheel dynamics, rates"/>
  <arg name="initial_x" default="0.0" doc="m, start x in map (scenario start)"/>
  <arg name="initial_y" default="0.0" doc="m, start y in map"/>
  <arg name="initial_yaw" default="0.0" doc="rad, start heading in map"/>
  <arg name="speed" default="1.0" doc="real-time factor of the simulated clock"/>
  <arg name="publish_clock" default="true" doc="sim_base owns /clock"/>
  <arg name="time_constant_s" default="0.05" doc="s, wheel first-order lag"/>
  <node pkg="mecanum_base" type="sim_base" name="sim_base" output="screen" required="true">
    <rosparam command="load" file="$(arg base_config)"/>
    <rosparam command="load" file="$(arg sim_config)"/>
    <param name="initial_x" value="$(arg initial_x)" type="double"/>
    <param name="initial_y" value="$(arg initial_y)" type="double"/>
    <param name="initial_yaw" value="$(arg initial_yaw)" type="double"/>
    <param name="speed" value="$(arg speed)" type="double"/>
    <param name="publish_clock" value="$(arg publish_clock)"/>
    <param name="time_constant_s" value="$(arg time_constant_s)" type="double"/>
  </node>
</launch>
