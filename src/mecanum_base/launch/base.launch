<!-- base_node: /cmd_vel -> /wheel_cmd (watchdog, saturation), /wheel_states -> /odom + tf odom->base_link.
     Included by sim.launch and robot.launch. -->
<launch>
  <arg name="base_config" default="$(find mecanum_base)/config/base.yaml" doc="base_node parameters (the geometry is config/robot.yaml; geometry keys set here override it)"/>
  <arg name="cmd_vel_timeout" default="0.25" doc="s, watchdog timeout"/>
  <node pkg="mecanum_base" type="base" name="base_node" output="screen" required="true">
    <rosparam command="load" file="$(arg base_config)"/>
    <param name="cmd_vel_timeout" value="$(arg cmd_vel_timeout)"/>
  </node>
</launch>
