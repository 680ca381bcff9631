<!-- The navigation nodes shared by sim.launch and robot.launch: hedge_bridge (Marvelmind fixes ->
     /robot/odometry, /hedgehogs/odometry), base_node (/cmd_vel -> /wheel_cmd, /odom),
     obstacle_tracker (/obstacles) and mpc_dcbf (/cmd_vel). Every argument is documented in
     src/mecanum_nav/README.md, section "Launch files". -->
<launch>
  <arg name="scenario" default="" doc="scenario name or path: its static obstacles, moving obstacles' addresses and radii, controller settings and reference ('' = none: goals from RViz)"/>
  <arg name="controller_config" default="" doc="YAML file of ControllerSettings fields for mpc_dcbf when no scenario is given, read by the node ('' = the core's defaults)"/>
  <arg name="controller_overrides" default="{}" doc="YAML mapping of ControllerSettings fields applied last, e.g. &quot;{gamma: 0.2}&quot;"/>
  <arg name="tracker_config" default="$(find mecanum_nav)/config/obstacle_tracker.yaml" doc="obstacle_tracker parameters (static obstacles, hedgehog addresses and radii)"/>
  <arg name="mpc_config" default="$(find mecanum_nav)/config/mpc_dcbf.yaml" doc="mpc_dcbf node parameters"/>
  <arg name="wait_for_mission_start" default="false" doc="true: a scenario's reference starts at /mission/start (sim_obstacles)"/>
  <arg name="initial_yaw" default="0.0" doc="rad, heading hedge_bridge assumes until motion makes it observable"/>
  <arg name="latency_s" default="0.05" doc="s, Marvelmind fix latency hedge_bridge compensates"/>
  <arg name="bridge_config" default="$(find marvelmind_bridge)/config/bridge.yaml" doc="hedge_bridge parameters"/>
  <arg name="base_config" default="$(find mecanum_base)/config/base.yaml" doc="base_node parameters (the geometry is config/robot.yaml; geometry keys set here override it)"/>
  <arg name="driver_ns" default="" doc="namespace of the Marvelmind driver topics (hedge_pos_ang, ...), '' = global"/>
  <arg name="localisation_timeout_s" default="" doc="s, hedge_bridge stale_timeout_s override ('' = bridge_config's)"/>
  <arg name="odometry_timeout_s" default="0.15" doc="s, mpc_dcbf stops when /robot/odometry is older"/>
  <arg name="output" default="log" doc="screen | log for the nodes' console output"/>
  <!-- A fleet robot (README "Fleet in the graph"): the including file puts this file in the
       robot's namespace (<group ns="NAME">); every topic and private parameter below is relative,
       so at the root they are the single robot's global names. -->
  <arg name="robot" default="" doc="the robot's name in a fleet ('' = the single robot): its tf frames become NAME/odom, NAME/base_link"/>
  <arg name="robot_address" default="" doc="the robot's hedgehog address ('' = bridge_config's and tracker_config's); mounting offset 0 unless robot.launch sets it"/>
  <arg name="obstacle_addresses" default="" doc="YAML list of hedgehog addresses tracked as moving obstacles, e.g. the other fleet robots' ('' = tracker_config's)"/>
  <arg name="obstacle_radii" default="" doc="YAML list of their radii [m], same order"/>
  <arg name="fleet_addresses" default="" doc="YAML list of the other fleet robots' hedgehog addresses: mpc_dcbf publishes its plan on /fleet/plan_ROBOT_ADDRESS and reads theirs (shared avoidance; '' = not a fleet robot)"/>
  <arg name="shared_avoidance" default="" doc="true: fleet robots share their plans (reciprocal share of the barrier); false: constant-velocity prediction, the ablation ('' = mpc_config's)"/>

  <include file="$(find marvelmind_bridge)/launch/hedge_bridge.launch">
    <arg name="config" value="$(arg bridge_config)"/>
    <arg name="initial_yaw" value="$(arg initial_yaw)"/>
    <arg name="latency_s" value="$(arg latency_s)"/>
    <arg name="driver_ns" value="$(arg driver_ns)"/>
    <arg name="output" value="$(arg output)"/>
  </include>
  <param name="hedge_bridge/stale_timeout_s" value="$(arg localisation_timeout_s)" type="double"
         if="$(eval localisation_timeout_s != '')"/>

  <include file="$(find mecanum_base)/launch/base.launch">
    <arg name="base_config" value="$(arg base_config)"/>
  </include>

  <node pkg="mecanum_nav" type="obstacle_tracker" name="obstacle_tracker" output="$(arg output)"
        required="true">
    <rosparam command="load" file="$(arg tracker_config)"/>
    <param name="scenario" value="$(arg scenario)"/>
    <remap from="hedge_pos_ang" to="$(arg driver_ns)/hedge_pos_ang" if="$(eval driver_ns != '')"/>
  </node>

  <node pkg="mecanum_nav" type="mpc_dcbf" name="mpc_dcbf" output="$(arg output)"
        required="true">
    <rosparam command="load" file="$(arg mpc_config)"/>
    <param name="controller_config" value="$(arg controller_config)"/>
    <rosparam param="controller_overrides" subst_value="true">$(arg controller_overrides)</rosparam>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="wait_for_mission_start" value="$(arg wait_for_mission_start)"/>
    <param name="odometry_timeout_s" value="$(arg odometry_timeout_s)" type="double"/>
  </node>
  <!-- Per robot (after the nodes' own parameter files, which they override). -->
  <group if="$(eval robot_address != '')">
    <rosparam param="hedge_bridge/robot_hedgehogs" subst_value="true">[{address: $(arg robot_address), offset_x_m: 0.0, offset_y_m: 0.0}]</rosparam>
    <param name="hedge_bridge/hedge_pos_address" value="$(arg robot_address)" type="int"/>
    <param name="obstacle_tracker/robot_address" value="$(arg robot_address)" type="int"/>
  </group>
  <group if="$(eval fleet_addresses not in ('', '[]') and robot_address != '')">
    <param name="mpc_dcbf/robot_address" value="$(arg robot_address)" type="int"/>
    <rosparam param="mpc_dcbf/fleet_addresses" subst_value="true">$(arg fleet_addresses)</rosparam>
  </group>
  <param name="mpc_dcbf/shared_avoidance" value="$(arg shared_avoidance)" type="bool"
         if="$(eval shared_avoidance != '')"/>
  <group if="$(eval obstacle_addresses != '')">
    <rosparam param="obstacle_tracker/obstacle_addresses" subst_value="true">$(arg obstacle_addresses)</rosparam>
    <rosparam param="obstacle_tracker/obstacle_radii_m" subst_value="true">$(arg obstacle_radii)</rosparam>
  </group>
  <group if="$(eval robot != '')">
    <param name="hedge_bridge/odom_frame" value="$(arg robot)/odom"/>
    <param name="hedge_bridge/base_frame" value="$(arg robot)/base_link"/>
    <param name="base_node/odom_frame" value="$(arg robot)/odom"/>
    <param name="base_node/base_frame" value="$(arg robot)/base_link"/>
  </group>
</launch>
