"""Command-line helpers for launch files: ``scenario_value <scenario> <field> [robot]`` prints one
value of a scenario (validated by the loader), so sim.launch can hand the start pose to sim_base
with ``<param command=...>``. Fields of a single-robot scenario: start_x, start_y, start_yaw [m, m,
rad], duration [s], name, localisation_timeout_s [s] (see
:func:`mecanum_nav.graph_wiring.localisation_timeout_s`); of a fleet scenario: hedgehog_robots
(sim_hedgehogs' ``robots``, JSON), duration, name, and with a robot name robot_scenario (writes
that robot's single-robot view to ``~/.ros/mecanum_nav/fleet_views/FLEET/ROBOT.yaml`` and prints
its path). A single-robot field of a fleet scenario fails, naming ``fleet:=true``."""
import json
import os
import sys

from mecanum_nav.graph_wiring import (  # noqa: F401  (ROBOT_HEDGEHOGS: offline.feed's import)
    ROBOT_HEDGEHOGS, hedgehog_robots, localisation_timeout_s, require_fleet, scenario_hedgehogs,
    write_robot_view)

FIELDS = ('start_x', 'start_y', 'start_yaw', 'duration', 'name', 'localisation_timeout_s',
          'hedgehog_robots', 'robot_scenario')
VIEW_FOLDER = os.path.join('~', '.ros', 'mecanum_nav', 'fleet_views')


def scenario_value(name, field, robot=None):
    from mecanum_nav.scenario import load_scenario
    if field not in FIELDS:
        raise ValueError('unknown field %r: accepted %s' % (field, ', '.join(sorted(FIELDS))))
    scenario = load_scenario(name)
    if field == 'duration':
        return float(scenario.duration)
    if field == 'name':
        return scenario.name
    if field == 'hedgehog_robots':
        return json.dumps(hedgehog_robots(scenario))
    if field == 'robot_scenario':
        folder = os.path.join(os.path.expanduser(VIEW_FOLDER), scenario.name)
        return write_robot_view(scenario, robot, folder)
    require_fleet(scenario, False)
    if field == 'localisation_timeout_s':
        return localisation_timeout_s(scenario_hedgehogs(scenario))
    return float(scenario.start[('start_x', 'start_y', 'start_yaw').index(field)])


def scenario_value_main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) not in (2, 3) or (argv[1] == 'robot_scenario') != (len(argv) == 3):
        sys.stderr.write('usage: scenario_value <scenario name or path> <%s> '
                         '(robot_scenario: <robot name>)\n' % '|'.join(FIELDS))
        return 2
    try:
        value = scenario_value(*argv)
    except (OSError, ValueError) as error:
        sys.stderr.write('scenario_value: %s\n' % error)
        return 1
    sys.stdout.write('%r\n' % value if isinstance(value, float) else '%s\n' % value)
    return 0


if __name__ == '__main__':
    sys.exit(scenario_value_main())
