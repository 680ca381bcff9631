"""sim_obstacles node (scenario player): moves a scenario's obstacles on the ROS clock, publishes
their ground truth on /sim/obstacle_odometry (for sim_hedgehogs and mission_monitor) and starts
the mission on /mission/start once the robot's localisation is up. Every tick it also publishes
/sim/silent_hedgehogs (std_msgs/UInt8MultiArray): the addresses whose scenario ``silent``
intervals hold now (mission time), which sim_hedgehogs leaves out of the TDMA cycle.

Mission time: the scenario's t = 0 is the ROS time published (latched) on /mission/start, taken
``~start_delay_s`` after the first /robot/odometry (the whole graph is then running). Before that
the moving obstacles stand still at their t = 0 positions. With ``~wait_for_controller`` the
mission also waits for mpc_dcbf to report ready (a status not 'stopped'). mpc_dcbf_node
(wait_for_mission_start) and mission_monitor use the same instant, so obstacle motion and
reference stay in step.
"""
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from std_msgs.msg import Time, UInt8MultiArray
from visualization_msgs.msg import MarkerArray

from mecanum_common.ros.node import guarded_timer, make_updater, or_exit, read_settings
from mecanum_nav import markers
from mecanum_nav.msg import ControllerStatus
from mecanum_nav.node_settings import SimObstaclesSettings
from mecanum_nav.ros import marker_msgs
from mecanum_nav.ros.namespaces import robot_names, robot_topic

NODE = 'sim_obstacles'


def obstacle_odometry(frame_id, stamp, address, x, y, vx, vy):
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.child_frame_id = 'obstacle_%d' % address
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = vx, vy
    return msg


class SimObstaclesNode:
    def __init__(self, scenario, rate_hz, start_delay_s, frame_id, wait_for_robot,
                 wait_for_controller):
        self.scenario = scenario
        self.frame_id = frame_id
        self.start_delay_s = start_delay_s
        self.mission_start = None
        self.robot_seen = None
        self.pub_obstacles = rospy.Publisher('/sim/obstacle_odometry', Odometry, queue_size=20)
        self.pub_start = rospy.Publisher('/mission/start', Time, queue_size=1, latch=True)
        self.pub_silent = rospy.Publisher('/sim/silent_hedgehogs', UInt8MultiArray, queue_size=2,
                                          latch=True)
        self.silent = None
        self.pub_markers = rospy.Publisher('~markers', MarkerArray, queue_size=2)
        self.updater = make_updater('simulation')
        self.updater.add('scenario player', self.diagnose)
        self.mission_time_s = 0.0
        self.period_s = 1.0 / rate_hz
        # per robot (a fleet: every robot; README "Fleet in the graph"): the mission starts when
        # each one is localised and its controller is ready
        self.robots = robot_names(scenario)
        self.controller_ready = {robot: not wait_for_controller for robot in self.robots}
        self.localised = set()
        if wait_for_robot:
            for robot in self.robots:
                rospy.Subscriber(robot_topic(robot, 'robot/odometry'), Odometry, self.on_robot,
                                 callback_args=robot, queue_size=1)
        else:
            self.robot_seen = rospy.Time(0)
        if wait_for_controller:
            # the controller may take long to start (CasADi build on a loaded machine): the
            # mission must not run without it
            for robot in self.robots:
                rospy.Subscriber(robot_topic(robot, 'mpc_dcbf/status'), ControllerStatus,
                                 self.on_status, callback_args=robot, queue_size=1)
        rospy.loginfo('%s: scenario %s, %d static and %d moving obstacles (hedgehogs %s)', NODE,
                      scenario.name, len(scenario.static_obstacles),
                      len(scenario.moving_obstacles),
                      [m.address for m in scenario.moving_obstacles])
        self.timer = guarded_timer(self.period_s, self.timer_step, NODE)

    def on_robot(self, _msg, robot):
        if self.robot_seen is not None or not self.controller_ready[robot]:
            return
        self.localised.add(robot)
        if len(self.localised) == len(self.robots):
            self.robot_seen = rospy.Time.now()
            rospy.loginfo('%s: robot localisation and controller are up%s; mission starts in '
                          '%.1f s', NODE, ' for %s' % ', '.join(self.robots)
                          if self.robots != [''] else '', self.start_delay_s)

    def on_status(self, msg, robot):
        # ready = solving or waiting for the mission with fresh inputs (not stopped for them)
        if not self.controller_ready[robot] and msg.mode != ControllerStatus.MODE_STOPPED:
            self.controller_ready[robot] = True
            rospy.loginfo('%s: controller%s ready (%s)', NODE,
                          ' of ' + robot if robot else '', msg.mode_name)

    def diagnose(self, stat):
        """diagnostic_updater task 'sim_obstacles: scenario player'."""
        stat.summary(DiagnosticStatus.OK, 'mission running' if self.mission_start is not None
                     else 'waiting for /robot/odometry')
        stat.add('scenario', self.scenario.name)
        stat.add('mission_time_s', '%.2f' % self.mission_time_s)
        stat.add('moving_obstacles', len(self.scenario.moving_obstacles))
        return stat

    def timer_step(self, _event):
        now = rospy.Time.now()
        if now.is_zero():
            return   # simulated clock not running yet
        if self.mission_start is None and self.robot_seen is not None and \
                (now - self.robot_seen).to_sec() >= self.start_delay_s:
            self.mission_start = now
            self.pub_start.publish(Time(data=now))
            rospy.loginfo('%s: mission %s started at t = %.2f s', NODE, self.scenario.name,
                          now.to_sec())
        t = 0.0 if self.mission_start is None else (now - self.mission_start).to_sec()
        truth = []
        for obstacle in self.scenario.moving_obstacles:
            state = obstacle.state_at(t)
            vx, vy = (state.vx, state.vy) if self.mission_start is not None else (0.0, 0.0)
            self.pub_obstacles.publish(obstacle_odometry(self.frame_id, now, obstacle.address,
                                                         state.x, state.y, vx, vy))
            truth.append(state)
        self.mission_time_s = t
        silent = [o.address for o in self.scenario.moving_obstacles if o.is_silent(t)]
        if silent != self.silent:
            rospy.loginfo('%s: silent hedgehogs at t = %.2f s: %s', NODE, t, silent or 'none')
            self.silent = silent
        self.pub_silent.publish(UInt8MultiArray(data=bytes(bytearray(silent))))
        self.updater.update()
        if self.pub_markers.get_num_connections() > 0:
            out = [marker_msgs.delete_all(self.frame_id, now)]
            for state in truth:
                out.append(marker_msgs.disc(markers.NS_GROUND_TRUTH, state.id, state.x, state.y,
                                            state.radius, markers.COLOURS['text'], self.frame_id,
                                            now, 3.0 * self.period_s, height=0.005, alpha=0.35))
            self.pub_markers.publish(MarkerArray(markers=out))


def main():
    rospy.init_node(NODE)
    settings = read_settings(SimObstaclesSettings)
    from mecanum_nav.scenario import scenario_parameter
    scenario = or_exit(scenario_parameter, settings.scenario, rospy.get_name() + '/')
    SimObstaclesNode(scenario, settings.rate_hz, settings.start_delay_s, settings.frame_id,
                     settings.wait_for_robot, settings.wait_for_controller)
    rospy.spin()
