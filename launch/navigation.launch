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

  <include file="$(find marvelmind_bridge)/launch/hedge_bridge.launch">
    <arg name="config" value="$(arg bridge_config)"/>
    <arg name="initial_yaw" value="$(arg initial_yaw)"/>
    <arg name="latency_s" value="$(arg latency_s)"/>
    <arg name="driver_ns" value="$(arg driver_ns)"/>
    <arg name="output" value="$(arg output)"/>
  </include>
  <param name="/hedge_bridge/stale_timeout_s" value="$(arg localisation_timeout_s)" type="double"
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
</launch>
