"""What the launch files hand the nodes, computed from a scenario (plain data, no ROS): the
localisation timeout for the hedgehogs sharing the Marvelmind system and, for a fleet, each
robot's wiring in the graph (its single-robot scenario view as a file, its hedgehog, the other
robots as moving obstacles, its start pose). Used by the ``launch_helpers`` command line (launch
files) and by the fleet_launcher node."""
import os
import tempfile

import yaml

from mecanum_nav.scenario import fleet_robot_mapping, read_scenario_mapping

# Marvelmind shares its update rate round-robin (TDMA) between all hedgehogs: sim_hedgehogs'
# default total_rate_hz, one robot hedgehog.
MARVELMIND_TOTAL_RATE_HZ = 16.0
ROBOT_HEDGEHOGS = 1
# The wheels must stop within 0.5 s of the last fix: hedge_bridge's stale timeout plus mpc_dcbf's
# odometry timeout (0.15 s) plus one control period (0.1 s) and a bridge period (0.02 s) must stay
# below it, so the bridge may wait at most 0.2 s (3 fix periods at 16 Hz); with more hedgehogs the
# robot's own fix period grows and the timeout must cover a few missed fixes instead, or the robot
# stops at every dropout.
MIN_LOCALISATION_TIMEOUT_S = 0.2
MISSED_FIXES_TOLERATED = 3


def localisation_timeout_s(n_hedgehogs, total_rate_hz=MARVELMIND_TOTAL_RATE_HZ):
    """hedge_bridge stale timeout [s] for n_hedgehogs sharing a Marvelmind system of total_rate_hz:
    max(0.2 s, 3 robot fix periods), a robot fix period being n_hedgehogs / total_rate_hz."""
    if n_hedgehogs < 1 or not total_rate_hz > 0:
        raise ValueError('n_hedgehogs must be >= 1 and total_rate_hz > 0, got %r, %r'
                         % (n_hedgehogs, total_rate_hz))
    return max(MIN_LOCALISATION_TIMEOUT_S, MISSED_FIXES_TOLERATED * n_hedgehogs / total_rate_hz)


def scenario_hedgehogs(scenario):
    """Hedgehogs in the scenario's Marvelmind system: every robot's and every moving obstacle's."""
    robots = len(scenario.robots) if scenario.is_fleet else ROBOT_HEDGEHOGS
    return robots + len(scenario.moving_obstacles)


def require_fleet(scenario, fleet=True):
    """ValueError unless the scenario is (``fleet``) or is not (not ``fleet``) a fleet, saying
    which launch argument runs it."""
    if fleet and not scenario.is_fleet:
        raise ValueError('scenario %r has no robots: list; it is a single robot: run it without '
                         'fleet:=true' % scenario.name)
    if not fleet and scenario.is_fleet:
        raise ValueError('scenario %r is a fleet (robots %s): run sim.launch with fleet:=true'
                         % (scenario.name, ', '.join(r.name for r in scenario.robots)))


def fleet_robot(scenario, name):
    """The FleetRobot called ``name``; ValueError naming the robots there are."""
    require_fleet(scenario)
    for robot in scenario.robots:
        if robot.name == name:
            return robot
    raise ValueError('robot %r is not in fleet scenario %r (robots: %s)' % (
        name, scenario.name, ', '.join(r.name for r in scenario.robots)))


def hedgehog_robots(scenario):
    """sim_hedgehogs' ``robots`` parameter: robot name -> its hedgehogs (address, no offset)."""
    require_fleet(scenario)
    return {r.name: [{'address': r.address, 'offset_x_m': 0.0, 'offset_y_m': 0.0}]
            for r in scenario.robots}


def write_robot_view(scenario, name, folder):
    """Writes robot ``name``'s single-robot view of the fleet scenario (``fleet_robot_mapping``)
    to ``folder/NAME.yaml`` (atomically) and returns the path: mpc_dcbf's and obstacle_tracker's
    ``~scenario`` in the robot's namespace."""
    fleet_robot(scenario, name)
    path, data = read_scenario_mapping(scenario.source)
    index = [r.get('name') for r in data['robots']].index(name)
    default_name = os.path.splitext(os.path.basename(path))[0]
    view = fleet_robot_mapping(data, index, default_name)
    view['description'] = ('robot %s of fleet scenario %s (%s), written by the fleet launcher'
                           % (name, scenario.name, path))
    os.makedirs(folder, exist_ok=True)
    target = os.path.join(folder, name + '.yaml')
    handle, temporary = tempfile.mkstemp(dir=folder, suffix='.yaml.tmp')
    with os.fdopen(handle, 'w') as stream:
        yaml.safe_dump(view, stream, default_flow_style=None, sort_keys=False)
    os.replace(temporary, target)
    return target


def robot_wiring(scenario, name):
    """What robot ``name``'s nodes are given (fleet_robot.launch's arguments): ``address``, start
    ``initial_x``/``initial_y``/``initial_yaw`` [m, m, rad], ``localisation_timeout_s`` [s] for all
    the scenario's hedgehogs, and the other robots as moving obstacles: ``obstacle_addresses``
    with ``obstacle_radii`` [m] (their robot radii)."""
    robot = fleet_robot(scenario, name)
    others = [r for r in scenario.robots if r.name != name]
    start = robot.scenario.start
    return {
        'address': robot.address,
        'initial_x': float(start[0]), 'initial_y': float(start[1]),
        'initial_yaw': float(start[2]),
        'localisation_timeout_s': localisation_timeout_s(scenario_hedgehogs(scenario)),
        'obstacle_addresses': [r.address for r in others],
        'obstacle_radii': [float(r.scenario.controller.robot_radius) for r in others],
    }


__all__ = ['MARVELMIND_TOTAL_RATE_HZ', 'ROBOT_HEDGEHOGS', 'localisation_timeout_s',
           'scenario_hedgehogs', 'require_fleet', 'fleet_robot', 'hedgehog_robots',
           'write_robot_view', 'robot_wiring']
