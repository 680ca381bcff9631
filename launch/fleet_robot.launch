<!-- One simulated fleet robot in its namespace (started by sim.launch fleet:=true through the
     fleet_launcher node, which fills every argument from the fleet scenario): its sim_base (the
     first robot's owns /clock, the others follow it) and its navigation nodes with its view of the
     scenario, its hedgehog, and the other robots as moving obstacles. README "Fleet in the graph". -->
<launch>
  <arg name="robot" doc="robot name = namespace"/>
  <arg name="scenario" doc="the robot's single-robot view of the fleet scenario (a file)"/>
  <arg name="address" doc="its hedgehog address"/>
  <arg name="initial_x" doc="m, start pose in map"/>
  <arg name="initial_y" doc="m"/>
  <arg name="initial_yaw" doc="rad"/>
  <arg name="obstacle_addresses" doc="YAML list: the other robots' hedgehog addresses"/>
  <arg name="obstacle_radii" doc="YAML list: their robot radii, m"/>
  <arg name="localisation_timeout_s" doc="s, hedge_bridge stale timeout for all the fleet's hedgehogs"/>
  <arg name="publish_clock" doc="this robot's sim_base owns /clock (exactly one robot)"/>
  <arg name="speed" default="1.0"/>
  <arg name="seed" default="0"/>
  <arg name="initial_yaw_std" default="0.05"/>
  <arg name="controller_overrides" default="{}"/>
  <arg name="odometry_timeout_s" default="0.15"/>
  <arg name="latency_s" default="0.05"/>
  <arg name="output" default="log"/>
  <arg name="shared_avoidance" default="true" doc="true: the robots share their plans on /fleet/plan_ADDRESS; false: the ablation"/>
  <group ns="$(arg robot)">
    <include file="$(find mecanum_base)/launch/sim_base.launch">
      <arg name="speed" value="$(arg speed)"/>
      <arg name="publish_clock" value="$(arg publish_clock)"/>
      <arg name="initial_x" value="$(arg initial_x)"/>
      <arg name="initial_y" value="$(arg initial_y)"/>
      <arg name="initial_yaw" value="$(arg initial_yaw)"/>
    </include>
    <param name="sim_base/seed" value="$(arg seed)" type="int"/>
    <param name="sim_base/base_frame" value="$(arg robot)/base_link"/>
    <include file="$(dirname)/navigation.launch">
      <arg name="scenario" value="$(arg scenario)"/>
      <arg name="controller_overrides" value="$(arg controller_overrides)"/>
      <arg name="wait_for_mission_start" value="true"/>
      <arg name="initial_yaw" value="$(arg initial_yaw)"/>
      <arg name="localisation_timeout_s" value="$(arg localisation_timeout_s)"/>
      <arg name="odometry_timeout_s" value="$(arg odometry_timeout_s)"/>
      <arg name="latency_s" value="$(arg latency_s)"/>
      <arg name="output" value="$(arg output)"/>
      <arg name="robot" value="$(arg robot)"/>
      <arg name="robot_address" value="$(arg address)"/>
      <arg name="obstacle_addresses" value="$(arg obstacle_addresses)"/>
      <arg name="obstacle_radii" value="$(arg obstacle_radii)"/>
      <!-- the obstacles of a fleet robot are exactly the other robots: their plans -->
      <arg name="fleet_addresses" value="$(arg obstacle_addresses)"/>
      <arg name="shared_avoidance" value="$(arg shared_avoidance)"/>
    </include>
    <param name="hedge_bridge/initial_yaw_std_rad" type="double" value="$(arg initial_yaw_std)"/>
  </group>
</launch>
