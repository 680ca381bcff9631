<!-- motor_driver: serial motor board <-> /wheel_cmd, /wheel_states. Included by robot.launch. -->
<launch>
  <arg name="base_config" default="$(find mecanum_base)/config/base.yaml" doc="base_node parameters, accepted and ignored (the geometry is config/robot.yaml; geometry keys set here override it)"/>
  <arg name="driver_config" default="$(find mecanum_base)/config/motor_driver.yaml" doc="port, encoder, polarity"/>
  <arg name="port" default="/dev/mecanum_motor_board" doc="serial device of the motor board"/>
  <arg name="baud" default="115200" doc="baud rate"/>
  <node pkg="mecanum_base" type="motor_driver" name="motor_driver" output="screen" respawn="true" respawn_delay="2">
    <rosparam command="load" file="$(arg base_config)"/>
    <rosparam command="load" file="$(arg driver_config)"/>
    <param name="port" value="$(arg port)"/>
    <param name="baud" value="$(arg baud)" type="int"/>
  </node>
</launch>
