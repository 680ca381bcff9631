<!-- The navigation stack on the robot (the paper's Jetson): Marvelmind driver, motor-board
     driver, hedge_bridge, base_node, obstacle_tracker, mpc_dcbf. No simulation nodes.
       roslaunch launch/robot.launch hedge_port:=/dev/marvelmind motor_port:=/dev/mecanum_motor_board
     Goals come from RViz ("2D Nav Goal", launch/monitor.launch on the base station) or
     /move_base_simple/goal; a scenario file gives a trajectory and static obstacles instead.
     A fleet robot runs the same file in its namespace (README "Two real robots on one Marvelmind
     map"), its tracker knowing the other robots' hedgehogs:
       roslaunch launch/robot.launch robot:=robot0 robot_address:=1 other_robot_addresses:="[2]" other_robot_radii:="[0.235]"
     Arguments: top-level README.md, section "Launch files". -->
<launch>
  <!-- numpy's OpenBLAS worker threads busy-wait between the nodes' small matrix products and burn
       a core each in a multi-threaded rospy node: one thread per node (applies to every node
       below, included files too). -->
  <env name="OPENBLAS_NUM_THREADS" value="1"/>
  <env name="OMP_NUM_THREADS" value="1"/>
  <!-- Marvelmind driver: upstream hedge_rcv_bin when the installed marvelmind_nav is the upstream
       package (not this workspace's message-only copy), else marvelmind_bridge/hedge_serial. -->
  <arg name="upstream_marvelmind" default="$(eval find('marvelmind_nav') != find('mecanum_nav').replace('mecanum_nav', 'marvelmind_nav'))" doc="true: upstream hedge_rcv_bin; false: hedge_serial (default: upstream when installed system-wide)"/>
  <arg name="hedge_port" default="/dev/ttyACM0" doc="serial device of the Marvelmind modem / hedgehog (a udev symlink such as /dev/marvelmind is better)"/>
  <arg name="hedge_baud" default="500000" doc="bit/s; ignored over USB, must match the Dashboard for the UART"/>
  <arg name="robot_address" default="5" doc="Marvelmind address of the robot's hedgehog"/>
  <arg name="hedge_offset_x" default="0.0" doc="m, hedgehog mounting point in base_link, x forward"/>
  <arg name="hedge_offset_y" default="0.0" doc="m, hedgehog mounting point in base_link, y left"/>
  <arg name="obstacle_addresses" default="[11]" doc="hedgehog addresses carried by moving obstacles (YAML list)"/>
  <arg name="obstacle_radii" default="[0.1]" doc="their radii in m (YAML list, same order)"/>
  <arg name="motor_port" default="/dev/mecanum_motor_board" doc="serial device of the motor board"/>
  <arg name="motor_baud" default="115200" doc="bit/s of the motor board"/>
  <arg name="scenario" default="" doc="optional scenario (trajectory, static obstacles, controller settings); '' = goals from RViz"/>
  <arg name="controller_config" default="$(find mecanum_nav)/config/controller.yaml" doc="YAML file of ControllerSettings fields ('' = the core's defaults); ignored when a scenario is given"/>
  <arg name="controller_overrides" default="{}" doc="YAML mapping of ControllerSettings fields applied last"/>
  <arg name="tracker_config" default="$(find mecanum_nav)/config/obstacle_tracker.yaml" doc="obstacle_tracker parameters, incl. static_obstacles"/>
  <arg name="initial_yaw" default="0.0" doc="rad, heading the robot is placed with (single hedgehog: heading is observable only once it moves)"/>
  <arg name="latency_s" default="0.05" doc="s, Marvelmind fix latency compensated by hedge_bridge"/>
  <arg name="record" default="false" doc="rosbag of all topics (~/.ros/mecanum_robot_*.bag)"/>
  <arg name="output" default="screen" doc="screen | log"/>
  <arg name="robot" default="" doc="the robot's name in a fleet, also its namespace ('' = the single robot, global names)"/>
  <arg name="other_robot_addresses" default="[]" doc="hedgehog addresses of the other fleet robots (YAML list), tracked as moving obstacles"/>
  <arg name="other_robot_radii" default="[]" doc="their robot radii in m (YAML list, same order)"/>
  <arg name="shared_avoidance" default="true" doc="with other_robot_addresses: true = share plans with them on /fleet/plan_ADDRESS (reciprocal share of the barrier); false = constant-velocity prediction (the ablation)"/>

  <param name="/use_sim_time" value="false"/>

  <group ns="$(eval robot or '/')">

  <node if="$(arg upstream_marvelmind)" pkg="marvelmind_nav" type="hedge_rcv_bin"
        name="hedge_rcv_bin" args="$(arg hedge_port) $(arg hedge_baud)" output="$(arg output)"
        respawn="true" respawn_delay="2"/>
  <node unless="$(arg upstream_marvelmind)" pkg="marvelmind_bridge" type="hedge_serial"
        name="hedge_serial" output="$(arg output)" respawn="true" respawn_delay="2">
    <rosparam command="load" file="$(find marvelmind_bridge)/config/hedge_serial.yaml"/>
    <param name="port" value="$(arg hedge_port)"/>
    <param name="baud" value="$(arg hedge_baud)" type="int"/>
  </node>

  <include file="$(find mecanum_base)/launch/motor_driver.launch">
    <arg name="port" value="$(arg motor_port)"/>
    <arg name="baud" value="$(arg motor_baud)"/>
  </include>

  <!-- Stop latency after the last Marvelmind fix = this + mpc_dcbf's odometry timeout (0.15 s)
       + one control period (0.1 s). 0.2 s suits one hedgehog at 16 Hz; with N hedgehogs sharing
       the system use about 3 x N / rate (README, "Hardware bring-up"). '' = bridge.yaml (1.0 s). -->
  <arg name="localisation_timeout_s" default="" doc="s, hedge_bridge stale timeout ('' = bridge.yaml)"/>
  <include file="$(dirname)/navigation.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="controller_config" value="$(arg controller_config)"/>
    <arg name="controller_overrides" value="$(arg controller_overrides)"/>
    <arg name="tracker_config" value="$(arg tracker_config)"/>
    <arg name="initial_yaw" value="$(arg initial_yaw)"/>
    <arg name="latency_s" value="$(arg latency_s)"/>
    <arg name="localisation_timeout_s" value="$(arg localisation_timeout_s)"/>
    <arg name="output" value="$(arg output)"/>
    <arg name="robot" value="$(arg robot)"/>
    <arg name="robot_address" value="$(arg robot_address)"/>
    <!-- the moving obstacles' hedgehogs, then the other robots' -->
    <arg name="obstacle_addresses" value="$(eval str(eval(obstacle_addresses) + eval(other_robot_addresses)))"/>
    <arg name="obstacle_radii" value="$(eval str(eval(obstacle_radii) + eval(other_robot_radii)))"/>
    <arg name="fleet_addresses" value="$(arg other_robot_addresses)"/>
    <arg name="shared_avoidance" value="$(arg shared_avoidance)"/>
  </include>
  <!-- The hedgehog's mounting offset (overrides navigation.launch's zero offset). -->
  <rosparam param="hedge_bridge/robot_hedgehogs" subst_value="true">[{address: $(arg robot_address), offset_x_m: $(arg hedge_offset_x), offset_y_m: $(arg hedge_offset_y)}]</rosparam>

  <node pkg="rosbag" type="record" name="record" args="-a -o mecanum_robot" if="$(arg record)"/>
  </group>
</launch>
