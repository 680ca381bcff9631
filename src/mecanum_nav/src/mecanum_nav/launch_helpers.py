"""Command-line helpers for launch files: ``scenario_value <scenario> <field>`` prints one value of
a scenario (validated by the loader), so sim.launch can hand the start pose to sim_base with
``<param command=...>``. Fields: start_x, start_y, start_yaw [m, m, rad], duration [s], name."""
import sys


def scenario_value(name, field):
    from mecanum_nav.scenario import load_scenario
    scenario = load_scenario(name)
    values = {'start_x': float(scenario.start[0]), 'start_y': float(scenario.start[1]),
              'start_yaw': float(scenario.start[2]), 'duration': float(scenario.duration),
              'name': scenario.name}
    if field not in values:
        raise ValueError('unknown field %r: accepted %s' % (field, ', '.join(sorted(values))))
    return values[field]


def scenario_value_main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        sys.stderr.write('usage: scenario_value <scenario name or path> '
                         '<start_x|start_y|start_yaw|duration|name>\n')
        return 2
    try:
        value = scenario_value(argv[0], argv[1])
    except (OSError, ValueError) as error:
        sys.stderr.write('scenario_value: %s\n' % error)
        return 1
    sys.stdout.write('%r\n' % value if isinstance(value, float) else '%s\n' % value)
    return 0


if __name__ == '__main__':
    sys.exit(scenario_value_main())
