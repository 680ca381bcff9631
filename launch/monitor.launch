<!-- RViz only, for the base station (second computer) or next to sim.launch. Point
     ROS_MASTER_URI at the robot and set ROS_IP (README "Two machines").
       roslaunch launch/monitor.launch -->
<launch>
  <arg name="config" default="$(dirname)/../rviz/mecanum_nav.rviz" doc="RViz configuration"/>
  <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg config)" required="false"/>
</launch>
