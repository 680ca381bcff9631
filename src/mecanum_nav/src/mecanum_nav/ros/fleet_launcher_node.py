"""fleet_launcher node: the robots of a fleet scenario in the graph (sim.launch fleet:=true).

roslaunch cannot loop over a list while it parses, so sim.launch starts this node, which reads
the scenario and starts ``~robot_launch`` (launch/fleet_robot.launch) once per robot through the
roslaunch API, in the robot's namespace, with the robot's arguments (``graph_wiring.robot_wiring``:
its hedgehog, start pose, the other robots as moving obstacles, the localisation timeout; its
single-robot view of the scenario written to ``~view_folder``) and ``~args`` (sim.launch's
arguments shared by every robot). The first robot's sim_base owns /clock. When a required node of
a robot dies the robots' launch ends and so does this node (required in sim.launch); when this node
ends it stops the robots.

With ``~rviz`` (sim.launch's ``rviz``) it also writes the fleet's RViz configuration
(``mecanum_nav.rviz_config``: every robot's displays on its namespaced topics, a goal tool per
robot) to ``~view_folder``/fleet.rviz and starts ``~monitor_launch`` (launch/monitor.launch) with
it, next to the robots.
"""
import os
import time

import roslaunch
import rospy

from mecanum_common.ros.node import exit_on_parameter_error
from mecanum_common.settings import ParameterError
from mecanum_nav.graph_wiring import robot_wiring, write_robot_view
from mecanum_nav.rviz_config import write_fleet_rviz_config
from mecanum_nav.scenario import scenario_parameter

NODE = 'fleet_launcher'
SHARED_ARGS = ('speed', 'seed', 'initial_yaw_std', 'controller_overrides', 'odometry_timeout_s',
               'latency_s', 'output', 'shared_avoidance')


def launch_arguments(scenario, view_folder, shared):
    """[(robot name, ['arg:=value', ...])] for every robot of the fleet scenario."""
    result = []
    for index, robot in enumerate(scenario.robots):
        wiring = robot_wiring(scenario, robot.name)
        values = dict(shared, robot=robot.name,
                      scenario=write_robot_view(scenario, robot.name, view_folder),
                      publish_clock=str(index == 0).lower(),
                      seed=str(int(shared.get('seed', 0)) + index))
        values.update({key: str(value) for key, value in wiring.items()})
        result.append((robot.name, ['%s:=%s' % item for item in sorted(values.items())]))
    return result


def read_parameters():
    namespace = rospy.get_name() + '/'
    try:
        scenario = scenario_parameter(rospy.get_param('~scenario', ''), namespace)
        if not scenario.is_fleet:
            raise ParameterError('scenario', scenario.name, "a fleet scenario (robots:); this "
                                 "one is a single robot: run sim.launch without fleet:=true",
                                 namespace)
        robot_launch = rospy.get_param('~robot_launch', '')
        if not os.path.isfile(robot_launch):
            raise ParameterError('robot_launch', robot_launch, 'a launch file', namespace)
        shared = rospy.get_param('~args', {})
        if not isinstance(shared, dict) or set(shared) - set(SHARED_ARGS):
            raise ParameterError('args', shared, 'a mapping of some of %s'
                                 % ', '.join(SHARED_ARGS), namespace)
        view_folder = os.path.expanduser(rospy.get_param(
            '~view_folder', '~/.ros/mecanum_nav/fleet_views/%s' % scenario.name))
        rviz = rospy.get_param('~rviz', False)
        if not isinstance(rviz, bool):
            raise ParameterError('rviz', rviz, 'true or false', namespace)
        monitor = None
        if rviz:
            monitor = (rospy.get_param('~monitor_launch', ''),
                       rospy.get_param('~rviz_template', ''))
            for name, path in zip(('monitor_launch', 'rviz_template'), monitor):
                if not os.path.isfile(path):
                    raise ParameterError(name, path, 'a file (needed with rviz: true)', namespace)
    except ParameterError as error:
        exit_on_parameter_error(error)
    return scenario, robot_launch, {k: str(v) for k, v in shared.items()}, view_folder, monitor


def rviz_launch(scenario, view_folder, monitor):
    """(monitor launch file, ['config:=...']) with the fleet's RViz configuration written to
    view_folder/fleet.rviz."""
    monitor_launch, template = monitor
    path = write_fleet_rviz_config(template, os.path.join(view_folder, 'fleet.rviz'),
                                   [robot.name for robot in scenario.robots])
    return monitor_launch, ['config:=%s' % path]


def main():
    rospy.init_node(NODE)
    scenario, robot_launch, shared, view_folder, monitor = read_parameters()
    robots = launch_arguments(scenario, view_folder, shared)
    for name, args in robots:
        rospy.loginfo('%s: robot %s: %s %s', NODE, name, robot_launch, ' '.join(args))
    launches = [(robot_launch, args) for _, args in robots]
    if monitor is not None:
        launches.append(rviz_launch(scenario, view_folder, monitor))
        rospy.loginfo('%s: RViz with %s', NODE, launches[-1][1][0])
    run_id = rospy.get_param('/run_id')
    roslaunch.configure_logging(run_id)
    parent = roslaunch.parent.ROSLaunchParent(run_id, launches)
    parent.start()
    rospy.on_shutdown(parent.shutdown)
    while not rospy.is_shutdown() and not parent.pm.is_shutdown:
        parent.spin_once()
        time.sleep(0.2)   # wall time: the robots' sim_base owns the clock
    if parent.pm.is_shutdown and not rospy.is_shutdown():
        rospy.logwarn('%s: the robots\' launch ended (a required node ended, or the launch '
                      'is shutting down)', NODE)
        parent.shutdown()
        raise SystemExit(1)
    parent.shutdown()
