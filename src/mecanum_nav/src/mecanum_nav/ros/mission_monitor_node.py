"""mission_monitor node: measures a simulated mission from ground truth (clearance, collisions,
tracking error, time to goal), prints progress, and at the end prints a summary and writes the
report (metrics.json and run_log.npz through the core's run log, mission.json, and the plots from
the offline report tool run as its own process); ends the launch when the mission is done or timed
out (it is a required node)."""
import dataclasses
import json
import math
import os
import re
import subprocess
import sys
import time
from collections import deque

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String, Time

from mecanum_common.conversions import quaternion_to_yaw
from mecanum_common.ros.node import guarded_timer, make_updater, or_exit, read_settings
from mecanum_nav.graph_wiring import write_robot_view
from mecanum_nav.mission import MissionJudge, RobotPairs, fleet_metrics
from mecanum_nav.msg import ControllerStatus, ObstacleArray
from mecanum_nav.node_settings import MissionMonitorSettings
from mecanum_nav.obstacle_tracker import tracking_errors
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.ros.namespaces import robot_topic
from mecanum_nav.runlog import RunLogRecorder, save_run

NODE = 'mission_monitor'
OBSTACLE_FRAME = re.compile(r'^obstacle_(\d+)$')
TRACKING_PAIRS_KEPT = 200000   # (tracked, true) obstacle samples kept for the report
FIGURES_TIMEOUT_S = 300.0      # wall time the offline report tool may take for the plots


def _rounded(value, digits=4):
    return round(value, digits) if math.isfinite(value) else None


def pose_of(msg):
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return np.array([p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w)])


def draw_figures(out, scenario, source=None):
    """The PNG figures of the run log saved in out, drawn by the offline report tool in a process
    of its own (this layer imports neither matplotlib nor the offline layer); ``source``: the
    scenario file (default: the scenario's own, or its shipped name)."""
    command = [sys.executable, '-m', 'mecanum_nav.offline.report', out,
               '--scenario', source or scenario.source or scenario.name]
    done = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          universal_newlines=True, timeout=FIGURES_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError('%s exited with %d: %s' % (' '.join(command), done.returncode,
                                                      done.stderr.strip()[-2000:]))


class RobotMission:
    """One robot's mission (the single robot's, or a fleet robot's in its namespace): its
    ground truth, estimate, command and controller status, its judge and run log against the
    scenario's obstacles, and its report."""

    def __init__(self, monitor, robot, scenario, options, fleet=None):
        self.monitor = monitor
        self.robot = robot
        self.scenario = scenario
        self.fleet = fleet   # the fleet scenario a fleet robot's view (``scenario``) comes from
        self.options = options
        s = scenario.controller
        self.robot_radius = s.robot_radius
        self.reference = scenario.reference()
        self.judge = MissionJudge(self.reference, options['goal_tolerance_m'],
                                  options['goal_tolerance_rad'], options['time_limit_s'],
                                  options['settle_s'], s.d_safe, options['clearance_tolerance_m'],
                                  options['min_duration_s'])
        self.recorder = RunLogRecorder(scenario_name=scenario.name, controller=s.controller,
                                       solver=s.solver, Ts=s.Ts, robot_radius=s.robot_radius,
                                       d_safe=s.d_safe)
        self.truth = None
        self.estimate = None
        self.u = np.zeros(3)
        self.status = None
        self.safety_counts = {}   # ControllerStatus.safety of the latest status, per recorded row
        # The tracker's moving obstacles against the ground truth: the tracking error in the report.
        self.tracking_pairs = deque(maxlen=TRACKING_PAIRS_KEPT)
        for topic, kind, callback in (
                ('sim/ground_truth', Odometry, self.on_truth),
                ('robot/odometry', Odometry, self.on_estimate), ('cmd_vel', Twist, self.on_cmd),
                ('mpc_dcbf/status', ControllerStatus, self.on_status),
                ('obstacles', ObstacleArray, self.on_tracked)):
            rospy.Subscriber(robot_topic(robot, topic), kind, callback, queue_size=5)

    def on_truth(self, msg):
        self.truth = pose_of(msg)

    def on_estimate(self, msg):
        self.estimate = pose_of(msg)

    def on_tracked(self, msg):
        """Pair every tracked moving obstacle with its ground truth predicted (at its velocity)
        to the array's stamp."""
        if self.monitor.mission_start is None:
            return
        stamp = msg.header.stamp.to_sec()
        for obstacle in msg.obstacles:
            truth = self.monitor.moving.get(obstacle.id)
            if obstacle.is_static or truth is None:
                continue
            dt = stamp - self.monitor.truth_stamp.get(obstacle.id, stamp)
            if abs(dt) > 0.5:
                continue   # ground truth too old to compare with
            self.tracking_pairs.append((
                (obstacle.position.x, obstacle.position.y, obstacle.velocity.x,
                 obstacle.velocity.y),
                (truth.x + dt * truth.vx, truth.y + dt * truth.vy, truth.vx, truth.vy)))

    def on_cmd(self, msg):
        self.u = np.array([msg.linear.x, msg.linear.y, msg.angular.z])

    def on_status(self, msg):
        self.status = msg

    def step(self, t, obstacles):
        """Records one row at mission time t; returns the judge's outcome (None while running)."""
        x = self.truth.copy()
        clearances = [math.hypot(x[0] - o.x, x[1] - o.y) - o.radius - self.robot_radius
                      for o in obstacles]
        outcome = self.judge.update(t, x, clearances)
        status = self.status
        extra = {}
        if status is not None:
            extra = dict(cost=status.cost, solve_time=status.solve_time, slack=status.max_slack,
                         success=status.success,
                         fallback=status.solver_status if status.fallback_used else None,
                         safety=status.safety or 'none')
            safety = status.safety or 'none'
            self.safety_counts[safety] = self.safety_counts.get(safety, 0) + 1
        self.recorder.append(t, x, self.u, self.reference.pose_at(t), obstacles,
                             x_measured=self.estimate if self.estimate is not None else x,
                             wall_time=time.monotonic() - self.monitor.wall_start, **extra)
        if t - self.monitor.last_progress >= self.options['progress_period_s']:
            rospy.loginfo('%s: %s%s', NODE, self.robot + ': ' if self.robot else '',
                          self.judge.progress_line(t, x))
        return outcome

    def report(self, out):
        """Writes the robot's report into out; returns (summary, metrics, tracking errors)."""
        verdict = self.judge.verdict()
        summary = dict(scenario=self.scenario.name, **verdict)
        metrics = {}
        try:
            judged = dataclasses.replace(self.scenario,
                                         goal_tolerance_m=self.options['goal_tolerance_m'],
                                         goal_tolerance_rad=self.options['goal_tolerance_rad'])
            plots = self.options['write_plots']
            # the raw series are kept either way (graph campaigns read inputs and solve times)
            metrics = save_run(self.recorder.to_log(), judged, out, run_log=True)
            if plots:
                # a fleet robot's view has no file of its own: its single-robot view is written
                # next to its report, for the report tool
                source = write_robot_view(self.fleet, self.robot, out) if self.fleet else None
                draw_figures(out, judged, source)
        except Exception as error:   # the verdict must still come out
            rospy.logerr('%s: writing the report failed: %r', NODE, error)
            summary['report_error'] = repr(error)
        summary['rms_tracking_error_m'] = metrics.get('rms_tracking_error_m')
        summary['collisions'] = metrics.get('collisions')
        summary['control_steps'] = metrics.get('control_steps')
        summary['solve_time_mean_ms'] = metrics.get('solve_time_mean_ms')
        summary['mission_start_s'] = self.monitor.mission_start.to_sec()
        summary['goal_tolerance_m'] = self.options['goal_tolerance_m']
        summary['goal_tolerance_rad'] = self.options['goal_tolerance_rad']
        summary['safety_counts'] = dict(sorted(self.safety_counts.items()))
        errors = tracking_errors(list(self.tracking_pairs))
        summary['obstacle_tracking'] = dict(
            samples=errors.samples, rms_position_m=_rounded(errors.position_rms_m),
            max_position_m=_rounded(errors.position_max_m),
            rms_velocity_m_s=_rounded(errors.velocity_rms_m_s),
            max_velocity_m_s=_rounded(errors.velocity_max_m_s))
        if self.status is not None:   # how the navigator ended (run_outcome reads it)
            summary['final_mode'] = self.status.mode_name
            summary['final_status'] = self.status.solver_status
        summary['out'] = out
        write_json(out, 'mission.json', summary)
        return summary, metrics, errors


def write_json(out, name, data):
    try:
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, name), 'w') as stream:
            json.dump(data, stream, indent=2)
            stream.write('\n')
    except OSError as error:
        rospy.logerr('%s: cannot write %s: %s', NODE, out, error)


def summary_lines(name, outcome, summary, errors):
    """The printed summary of one robot's mission."""
    lines = ['', '=== mission %s: %s ===' % (name, 'SUCCESS' if summary['success'] else 'FAILED'),
             'outcome: %s' % outcome,
             'time to goal: %s' % ('%.1f s' % summary['time_to_goal_s']
                                   if summary['time_to_goal_s'] is not None else '-'),
             'min clearance (ground truth): %s (limit %.3f m)' % (
                 '%.3f m' % summary['min_clearance_m'] if summary['min_clearance_m']
                 is not None else 'no obstacles', summary['clearance_limit_m']),
             'collisions: %s' % ('yes' if summary['collision'] else 'no'),
             'rms tracking error: %s m' % summary['rms_tracking_error_m'],
             'obstacle tracking (tracker vs ground truth): %s' % (
                 'RMS %.3f m / max %.3f m, RMS %.3f m/s / max %.3f m/s over %d samples' % (
                     errors.position_rms_m, errors.position_max_m, errors.velocity_rms_m_s,
                     errors.velocity_max_m_s, errors.samples)
                 if errors.samples else 'no moving obstacles')]
    return lines + ['problem: %s' % r for r in summary['reasons']]


class MissionMonitorNode:
    """Every robot's mission (one for a single-robot scenario, one per fleet robot, each in its
    namespace) and, for a fleet, every robot pair; done when every robot is done."""

    def __init__(self, scenario, options):
        self.scenario = scenario
        self.options = options
        self.radius_of = {m.address: m.radius for m in scenario.moving_obstacles}
        self.moving = {}
        self.truth_stamp = {}
        self.mission_start = None
        self.done = False
        self.last_progress = -math.inf
        self.wall_start = time.monotonic()
        self.pub_result = rospy.Publisher('~result', String, queue_size=1, latch=True)
        self.updater = make_updater('simulation')
        self.updater.add('mission', self.diagnose)
        self.summary = None
        # (Set before any subscriber: on_obstacle may run at once.)
        views = [(r.name, r.scenario) for r in scenario.robots] if scenario.is_fleet else \
            [('', scenario)]
        fleet = scenario if scenario.is_fleet else None
        self.missions = [RobotMission(self, name, view, options, fleet) for name, view in views]
        self.pairs = RobotPairs([view.controller.robot_radius for _, view in views])
        self.arrived = [None] * len(self.missions)   # mission time each robot arrived for good
        rospy.Subscriber('/sim/obstacle_odometry', Odometry, self.on_obstacle, queue_size=20)
        rospy.Subscriber('/mission/start', Time, self.on_start, queue_size=1)
        rospy.loginfo('%s: scenario %s%s, time limit %.0f s, goal tolerance %.3f m / %.3f rad, '
                      'report to %s', NODE, scenario.name, ' (robots %s)' % ', '.join(
                          name for name, _ in views) if scenario.is_fleet else '',
                      options['time_limit_s'], options['goal_tolerance_m'],
                      options['goal_tolerance_rad'], options['out'])
        self.timer = guarded_timer(1.0 / options['rate_hz'], self.timer_step, NODE)

    def on_obstacle(self, msg):
        match = OBSTACLE_FRAME.match(msg.child_frame_id)
        if match is None:
            return
        address = int(match.group(1))
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        self.moving[address] = ObstacleState(x=p.x, y=p.y, vx=v.x, vy=v.y,
                                             radius=self.radius_of.get(address, 0.1),
                                             id=address, is_static=False)
        self.truth_stamp[address] = msg.header.stamp.to_sec()

    def on_start(self, msg):
        if self.mission_start is None:
            self.mission_start = msg.data

    def obstacles(self):
        return list(self.scenario.static_obstacles) + [self.moving[a] for a in sorted(self.moving)]

    def diagnose(self, stat):
        """diagnostic_updater task 'mission_monitor: mission'."""
        if self.summary is not None:
            level = DiagnosticStatus.OK if self.summary['success'] else DiagnosticStatus.WARN
            message = 'mission %s' % ('succeeded' if self.summary['success'] else
                                      'failed: ' + '; '.join(self.summary['reasons']))
        else:
            level, message = DiagnosticStatus.OK, ('running' if self.mission_start is not None
                                                   else 'waiting for /mission/start')
        stat.summary(level, message)
        clearance = min(m.judge.min_clearance for m in self.missions)
        stat.add('scenario', self.scenario.name)
        stat.add('rows', sum(len(m.recorder) for m in self.missions))
        stat.add('min_clearance_m', 'none' if math.isinf(clearance) else '%.3f' % clearance)
        stat.add('collision', any(m.judge.collision for m in self.missions))
        if self.scenario.is_fleet:
            stat.add('min_robot_robot_clearance_m', 'none' if math.isinf(
                self.pairs.min_clearance) else '%.3f' % self.pairs.min_clearance)
            stat.add('robot_robot_collisions', self.pairs.contacts)
        return stat

    def timer_step(self, _event):
        now = rospy.Time.now()
        if not now.is_zero():
            self.updater.update()
        if self.done or self.mission_start is None or \
                any(m.truth is None for m in self.missions):
            return
        t = (now - self.mission_start).to_sec()
        if t < 0:
            return
        obstacles = self.obstacles()
        outcomes = [m.step(t, obstacles) for m in self.missions]
        self.pairs.update([m.truth[:2] for m in self.missions])
        if t - self.last_progress >= self.options['progress_period_s']:
            self.last_progress = t
        if all(outcome is not None for outcome in outcomes):
            self.done = True
            self.finish(outcomes, t)

    def finish(self, outcomes, t):
        out = self.options['out']
        if not self.scenario.is_fleet:
            summary, _, errors = self.missions[0].report(out)
            lines = summary_lines(self.scenario.name, outcomes[0], summary, errors)
        else:
            per_robot, lines, robots = {}, [], {}
            for mission, outcome in zip(self.missions, outcomes):
                robot_summary, metrics, errors = mission.report(os.path.join(out, mission.robot))
                robots[mission.robot], per_robot[mission.robot] = robot_summary, metrics
                lines += summary_lines(mission.scenario.name, outcome, robot_summary, errors)
            metrics = fleet_metrics(per_robot, self.pairs.min_clearance, self.pairs.contacts,
                                    [m.judge.reached_at for m in self.missions], t)
            write_json(out, 'metrics.json', metrics)
            reasons = ['%s: %s' % (name, reason) for name, s in robots.items()
                       for reason in s['reasons']]
            if self.pairs.contacts:
                reasons.append('%d robot-robot contacts' % self.pairs.contacts)
            summary = dict(
                scenario=self.scenario.name, success=not reasons, reasons=reasons,
                outcome='reached' if metrics['all_reached'] else 'timeout', robots=robots,
                **{key: metrics[key] for key in ('all_reached', 'min_robot_robot_clearance_m',
                                                 'robot_robot_collisions', 'makespan_s')},
                out=out)
            write_json(out, 'mission.json', summary)
            lines += ['', '=== fleet %s: %s ===' % (self.scenario.name, 'SUCCESS' if
                                                    summary['success'] else 'FAILED'),
                      'all reached: %s, makespan: %s s' % (summary['all_reached'],
                                                          summary['makespan_s']),
                      'min robot-robot clearance (ground truth): %s m, contacts: %d' % (
                          summary['min_robot_robot_clearance_m'],
                          summary['robot_robot_collisions'])]
        self.summary = summary
        self.pub_result.publish(String(data=json.dumps(summary)))
        lines.append('report: %s' % out)
        rospy.loginfo('%s: %s', NODE, '\n'.join(lines))
        if self.options['shutdown_when_done']:
            rospy.Timer(rospy.Duration(0.5), lambda _e: rospy.signal_shutdown('mission done'),
                        oneshot=True)


def options_from(settings, scenario):
    """The monitor's working values: the settings with their 'from the scenario' zeros resolved."""
    stamp = time.strftime('%Y%m%d-%H%M%S')
    default_out = os.path.expanduser('~/.ros/mecanum_nav/reports/%s-%s' % (scenario.name, stamp))
    options = dataclasses.asdict(settings)
    options.update(
        out=os.path.expanduser(settings.out) or default_out,
        rate_hz=settings.rate_hz or 1.0 / scenario.controller.Ts,
        time_limit_s=settings.time_limit_s or scenario.duration,
        goal_tolerance_m=settings.goal_tolerance_m or max(scenario.goal_tolerance_m,
                                                          settings.ground_truth_tolerance_m),
        goal_tolerance_rad=settings.goal_tolerance_rad or max(
            scenario.goal_tolerance_rad, settings.ground_truth_tolerance_rad))
    return options


def main():
    rospy.init_node(NODE)
    settings = read_settings(MissionMonitorSettings)
    from mecanum_nav.scenario import scenario_parameter
    scenario = or_exit(scenario_parameter, settings.scenario, rospy.get_name() + '/')
    MissionMonitorNode(scenario, options_from(settings, scenario))
    rospy.spin()
