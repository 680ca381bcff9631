<!-- The whole stack in simulation: sim_obstacles (scenario player), sim_base (wheels, ground
     truth, /clock), sim_hedgehogs (simulated Marvelmind), the navigation nodes, mission_monitor
     (ends the launch when the mission is done), optionally RViz and rosbag.
       roslaunch launch/sim.launch scenario:=setpoint_static speed:=2 rviz:=false
     Arguments: src/mecanum_nav/README.md, section "Launch files". -->
<launch>
  <!-- numpy's OpenBLAS worker threads busy-wait between the nodes' small matrix products and burn
       a core each in a multi-threaded rospy node: one thread per node (applies to every node
       below, included files too). -->
  <env name="OPENBLAS_NUM_THREADS" value="1"/>
  <env name="OMP_NUM_THREADS" value="1"/>
  <arg name="scenario" default="square_static_moving" doc="shipped scenario name (src/mecanum_nav/scenarios/) or path to a scenario YAML"/>
  <arg name="rviz" default="$(eval optenv('DISPLAY', '') != '')" doc="start RViz (default: when a display exists)"/>
  <arg name="record" default="false" doc="rosbag of all topics"/>
  <arg name="speed" default="1.0" doc="real-time factor of the simulated clock (sim_base /clock)"/>
  <arg name="seed" default="0" doc="seed of the Marvelmind noise, dropouts and outliers"/>
  <arg name="noise" default="true" doc="Marvelmind-like noise, dropouts and outliers on the simulated fixes"/>
  <arg name="out" default="" doc="report folder (default: ~/.ros/mecanum_nav/reports/SCENARIO-TIME)"/>
  <arg name="bag_prefix" default="$(eval (arg('out') + '/run') if arg('out') else 'mecanum_sim')" doc="rosbag -o prefix (default: out/run, else ~/.ros/mecanum_sim)"/>
  <arg name="time_limit" default="0" doc="s of simulated time until mission_monitor gives up (0 = the scenario's duration)"/>
  <arg name="shutdown_when_done" default="true" doc="mission_monitor ends the launch when done"/>
  <arg name="write_plots" default="true" doc="mission_monitor writes the PNG figures"/>
  <arg name="min_duration" default="0" doc="s of simulated time before mission_monitor may call the mission done (scenarios that start at the goal)"/>
  <arg name="clearance_tolerance" default="0.02" doc="m, mission success needs ground-truth clearance >= d_safe - this"/>
  <arg name="initial_yaw_std" default="0.05" doc="rad, hedge_bridge's trust in the start heading: the scenario's start yaw is exact in simulation (mpc_dcbf holds while the yaw std exceeds its max_yaw_std_rad)"/>
  <arg name="controller_overrides" default="{}" doc="YAML mapping of ControllerSettings fields, e.g. &quot;{controller: mpc}&quot;"/>
  <arg name="output" default="log" doc="screen | log for the nodes' console output (mission_monitor always prints)"/>
  <arg name="driver_ns" default="" doc="namespace the navigation nodes read the Marvelmind topics from ('' = where sim_hedgehogs publishes them); the fault-injection tests relay through one"/>
  <arg name="localisation_timeout_s" default="" doc="s, hedge_bridge stale timeout override ('' = its config)"/>
  <arg name="odometry_timeout_s" default="0.15" doc="s, mpc_dcbf stops when /robot/odometry is older"/>
  <arg name="latency_s" default="0.05" doc="s, simulated Marvelmind latency (also compensated by hedge_bridge)"/>
  <arg name="shared_avoidance" default="true" doc="fleet:=true: true = the robots share their plans (reciprocal share of the barrier, mpc_dcbf ~shared_avoidance); false = constant-velocity prediction of the others (the ablation)"/>
  <arg name="fleet" default="false" doc="true: the scenario lists robots: (a fleet), each robot in its namespace (README &quot;Fleet in the graph&quot;); a fleet scenario without it, or a single robot with it, stops with an error naming this argument"/>

  <param name="/use_sim_time" value="true"/>

  <node pkg="mecanum_nav" type="sim_obstacles" name="sim_obstacles" output="$(arg output)"
        required="true">
    <param name="scenario" value="$(arg scenario)"/>
  </node>

  <include file="$(find marvelmind_bridge)/launch/sim_hedgehogs.launch">
    <arg name="seed" value="$(arg seed)"/>
    <arg name="latency_s" value="$(arg latency_s)"/>
    <arg name="output" value="$(arg output)"/>
  </include>
  <param name="/sim_hedgehogs/noise_enabled" value="$(arg noise)"/>
  <param name="/sim_hedgehogs/dropouts_enabled" value="$(arg noise)"/>
  <param name="/sim_hedgehogs/outliers_enabled" value="$(arg noise)"/>

  <!-- A fleet: the robots are started by fleet_launcher, each in its namespace (roslaunch cannot
       loop over the scenario's robots while it parses). -->
  <group if="$(arg fleet)">
    <param name="/sim_hedgehogs/robots" type="yaml" command="/usr/bin/python3 -m mecanum_nav.offline.launch_helpers $(arg scenario) hedgehog_robots"/>
    <node pkg="mecanum_nav" type="fleet_launcher" name="fleet_launcher" output="screen" required="true">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="robot_launch" value="$(dirname)/fleet_robot.launch"/>
      <!-- RViz of a fleet: every robot's displays on its namespaced topics (fleet.rviz, written by
           fleet_launcher from rviz/mecanum_nav.rviz), started with the robots -->
      <param name="rviz" value="$(arg rviz)"/>
      <param name="monitor_launch" value="$(dirname)/monitor.launch"/>
      <param name="rviz_template" value="$(dirname)/../rviz/mecanum_nav.rviz"/>
      <rosparam param="args" subst_value="true">{speed: '$(arg speed)', seed: '$(arg seed)', initial_yaw_std: '$(arg initial_yaw_std)', controller_overrides: "$(arg controller_overrides)", odometry_timeout_s: '$(arg odometry_timeout_s)', latency_s: '$(arg latency_s)', output: '$(arg output)', shared_avoidance: '$(arg shared_avoidance)'}</rosparam>
    </node>
  </group>

  <group unless="$(arg fleet)">
    <include file="$(find mecanum_base)/launch/sim_base.launch">
      <arg name="speed" value="$(arg speed)"/>
    </include>
    <!-- The start pose comes from the scenario (validated by its loader). -->
    <param name="/sim_base/initial_x" type="double" command="/usr/bin/python3 -m mecanum_nav.offline.launch_helpers $(arg scenario) start_x"/>
    <param name="/sim_base/initial_y" type="double" command="/usr/bin/python3 -m mecanum_nav.offline.launch_helpers $(arg scenario) start_y"/>
    <param name="/sim_base/initial_yaw" type="double" command="/usr/bin/python3 -m mecanum_nav.offline.launch_helpers $(arg scenario) start_yaw"/>
    <param name="/sim_base/seed" value="$(arg seed)" type="int"/>

    <include file="$(dirname)/navigation.launch">
      <arg name="scenario" value="$(arg scenario)"/>
      <arg name="controller_overrides" value="$(arg controller_overrides)"/>
      <arg name="wait_for_mission_start" value="true"/>
      <arg name="driver_ns" value="$(arg driver_ns)"/>
      <arg name="localisation_timeout_s" value="$(arg localisation_timeout_s)"/>
      <arg name="odometry_timeout_s" value="$(arg odometry_timeout_s)"/>
      <arg name="latency_s" value="$(arg latency_s)"/>
      <arg name="output" value="$(arg output)"/>
    </include>
    <param name="/hedge_bridge/initial_yaw" type="double" command="/usr/bin/python3 -m mecanum_nav.offline.launch_helpers $(arg scenario) start_yaw"/>
    <param name="/hedge_bridge/initial_yaw_std_rad" type="double" value="$(arg initial_yaw_std)"/>
    <!-- Stale timeout from the scenario's hedgehog count (launch_helpers.localisation_timeout_s):
         0.2 s with the robot's hedgehog alone, 3 fix periods when obstacles share the 16 Hz. -->
    <param name="/hedge_bridge/stale_timeout_s" type="double" if="$(eval localisation_timeout_s == '')"
           command="/usr/bin/python3 -m mecanum_nav.offline.launch_helpers $(arg scenario) localisation_timeout_s"/>

  </group>

  <node pkg="mecanum_nav" type="mission_monitor" name="mission_monitor" output="screen"
        required="true">
    <param name="scenario" value="$(arg scenario)"/>
    <param name="out" value="$(arg out)"/>
    <param name="time_limit_s" value="$(arg time_limit)" type="double"/>
    <param name="shutdown_when_done" value="$(arg shutdown_when_done)"/>
    <param name="write_plots" value="$(arg write_plots)"/>
    <param name="min_duration_s" value="$(arg min_duration)" type="double"/>
    <param name="clearance_tolerance_m" value="$(arg clearance_tolerance)" type="double"/>
  </node>

  <node pkg="rosbag" type="record" name="record" args="-a -o $(arg bag_prefix)"
        if="$(arg record)"/>

  <include file="$(dirname)/monitor.launch" if="$(eval arg('rviz') and not arg('fleet'))"/>
</launch>
