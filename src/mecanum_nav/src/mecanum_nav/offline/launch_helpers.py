"""Command-line helpers for launch files: ``scenario_value <scenario> <field>`` prints one value of
a scenario (validated by the loader), so sim.launch can hand the start pose to sim_base with
``<param command=...>``. Fields: start_x, start_y, start_yaw [m, m, rad], duration [s], name,
localisation_timeout_s [s] (see :func:`localisation_timeout_s`)."""
import sys

# Marvelmind shares its update rate round-robin (TDMA) between all hedgehogs: sim_hedgehogs'
# default total_rate_hz, one robot hedgehog.
MARVELMIND_TOTAL_RATE_HZ = 16.0
ROBOT_HEDGEHOGS = 1
# The wheels must stop within 0.5 s of the last fix: hedge_bridge's stale timeout plus mpc_dcbf's
# odometry timeout (0.15 s) plus one control period (0.1 s) and a bridge period (0.02 s) must stay
# below it, so the bridge may wait at most 0.2 s (3 fix periods at 16 Hz); with more hedgehogs the robot's own fix period grows and the timeout must
# cover a few missed fixes instead, or the robot stops at every dropout.
MIN_LOCALISATION_TIMEOUT_S = 0.2
MISSED_FIXES_TOLERATED = 3


def localisation_timeout_s(n_hedgehogs, total_rate_hz=MARVELMIND_TOTAL_RATE_HZ):
    """hedge_bridge stale timeout [s] for n_hedgehogs sharing a Marvelmind system of total_rate_hz:
    max(0.2 s, 3 robot fix periods), a robot fix period being n_hedgehogs / total_rate_hz."""
    if n_hedgehogs < 1 or not total_rate_hz > 0:
        raise ValueError('n_hedgehogs must be >= 1 and total_rate_hz > 0, got %r, %r'
                         % (n_hedgehogs, total_rate_hz))
    return max(MIN_LOCALISATION_TIMEOUT_S, MISSED_FIXES_TOLERATED * n_hedgehogs / total_rate_hz)


def scenario_value(name, field):
    from mecanum_nav.scenario import load_scenario
    scenario = load_scenario(name)
    values = {'start_x': float(scenario.start[0]), 'start_y': float(scenario.start[1]),
              'start_yaw': float(scenario.start[2]), 'duration': float(scenario.duration),
              'name': scenario.name,
              'localisation_timeout_s': localisation_timeout_s(
                  ROBOT_HEDGEHOGS + len(scenario.moving_obstacles))}
    if field not in values:
        raise ValueError('unknown field %r: accepted %s' % (field, ', '.join(sorted(values))))
    return values[field]


def scenario_value_main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        sys.stderr.write('usage: scenario_value <scenario name or path> '
                         '<start_x|start_y|start_yaw|duration|name|localisation_timeout_s>\n')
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
