<launch>
  <!-- sim_hedgehogs: simulated Marvelmind driver from /sim/ground_truth and /sim/obstacle_odometry.
       Args:
         config     parameter file (README.md documents every parameter)
         seed       random seed of noise, dropouts and outliers
         latency_s  s, emission -> publication (pass the same value to hedge_bridge)
         output     screen | log -->
  <arg name="config" default="$(find marvelmind_bridge)/config/sim_hedgehogs.yaml"/>
  <arg name="seed" default="0"/>
  <arg name="latency_s" default="0.05"/>
  <arg name="output" default="log"/>
  <node pkg="marvelmind_bridge" type="sim_hedgehogs" name="sim_hedgehogs" output="$(arg output)">
    <rosparam command="load" file="$(arg config)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="latency_s" value="$(arg latency_s)"/>
  </node>
</launch>
