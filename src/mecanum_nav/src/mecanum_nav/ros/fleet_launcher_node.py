"""fleet_launcher node: the robots of a fleet scenario in the graph (sim.launch fleet:=true).

roslaunch cannot loop over a list while it parses, so sim.launch starts this node, which reads
the scenario and starts ``~robot_launch`` (launch/fleet_robot.launch) once per robot through the
roslaunch API, in the robot's namespace, with the robot's arguments (``graph_wiring.robot_wiring``:
its hedgehog, start pose, the other robots as moving obstacles, the localisation timeout; its
single-robot view of the scenario written to ``~view_folder``) and ``~args`` (sim.launch's
arguments shared by every robot). The first robot's sim_base owns /clock. When a required node of
a robot dies the robots' launch ends and so does this node (required in sim.launch); when this node
ends it stops the robots.
"""
import os
import time

import roslaunch
import rospy

from mecanum_common.ros.node import exit_on_parameter_error
from mecanum_common.settings import ParameterError
from mecanum_nav.graph_wiring import robot_wiring, write_robot_view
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
    except ParameterError as error:
        exit_on_parameter_error(error)
    return scenario, robot_launch, {k: str(v) for k, v in shared.items()}, view_folder


def main():
    rospy.init_node(NODE)
    scenario, robot_launch, shared, view_folder = read_parameters()
    robots = launch_arguments(scenario, view_folder, shared)
    for name, args in robots:
        rospy.loginfo('%s: robot %s: %s %s', NODE, name, robot_launch, ' '.join(args))
    run_id = rospy.get_param('/run_id')
    roslaunch.configure_logging(run_id)
    parent = roslaunch.parent.ROSLaunchParent(run_id, [(robot_launch, args)
                                                       for _, args in robots])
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
