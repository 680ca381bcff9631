<launch>
  <!-- hedge_serial: our Marvelmind serial driver (drop-in for upstream hedge_rcv_bin: same
       relative topics hedge_pos_ang, hedge_pos_a, hedge_pos, ...). Include from robot.launch.
       Args:
         port             serial device (USB: /dev/ttyACM0 or a udev symlink such as /dev/marvelmind)
         baud             bit/s; ignored over USB, must match the Dashboard on the hardware UART
                          (factory default 500000)
         publish_latency  also publish hedge_latency ([address, latency_s]) per position packet
         output           screen | log
       The topics are relative: wrap the include in <group ns="..."> to namespace them (then pass
       hedge_bridge.launch driver_ns:=/...). -->
  <arg name="port" default="/dev/ttyACM0"/>
  <arg name="baud" default="500000"/>
  <arg name="publish_latency" default="false"/>
  <arg name="output" default="log"/>
  <node pkg="marvelmind_bridge" type="hedge_serial" name="hedge_serial" output="$(arg output)">
    <rosparam command="load" file="$(find marvelmind_bridge)/config/hedge_serial.yaml"/>
    <param name="port" value="$(arg port)"/>
    <param name="baud" value="$(arg baud)"/>
    <param name="publish_latency" value="$(arg publish_latency)"/>
  </node>
</launch>
