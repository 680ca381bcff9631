"""Private-parameter readers for hedge_bridge and sim_hedgehogs: read once, check, name the culprit.

Each reader raises :class:`ParameterError` with the parameter's name, the value found and the
accepted range; the nodes' ``main()`` turns that into a fatal log line and exit code 2.
"""
import math

import rospy


class ParameterError(ValueError):
    pass


def _fail(name, value, accepted):
    raise ParameterError('parameter ~%s = %r is invalid; accepted: %s' % (name, value, accepted))


def get_float(name, default, low=-math.inf, high=math.inf, low_open=False):
    value = rospy.get_param('~' + name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(name, value, 'a number in %s%s, %s]' % ('(' if low_open else '[', low, high))
    value = float(value)
    too_low = value <= low if low_open else value < low
    if not math.isfinite(value) or too_low or value > high:
        _fail(name, value, 'a number in %s%s, %s]' % ('(' if low_open else '[', low, high))
    return value


def get_int(name, default, low, high):
    value = rospy.get_param('~' + name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        _fail(name, value, 'an integer in [%d, %d]' % (low, high))
    return value


def get_bool(name, default):
    value = rospy.get_param('~' + name, default)
    if not isinstance(value, bool):
        _fail(name, value, 'true or false')
    return value


def get_str(name, default, choices=None):
    value = rospy.get_param('~' + name, default)
    if not isinstance(value, str) or (choices is not None and value not in choices):
        _fail(name, value, 'one of %s' % list(choices) if choices else 'a string')
    return value


def get_float_list(name, default, length, low=-math.inf, high=math.inf):
    value = rospy.get_param('~' + name, default)
    if (not isinstance(value, (list, tuple)) or len(value) != length
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
            or any(not math.isfinite(v) or not low <= v <= high for v in value)):
        _fail(name, value, 'a list of %d numbers in [%s, %s]' % (length, low, high))
    return [float(v) for v in value]


def get_str_list(name, default, choices=None):
    value = rospy.get_param('~' + name, default)
    if (not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value)
            or (choices is not None and not set(value) <= set(choices))):
        _fail(name, value, 'a list of strings%s' % (' from %s' % list(choices) if choices else ''))
    return list(value)


def get_robot_hedgehogs(name, default):
    """The robot's hedgehog list ({address, offset_x_m, offset_y_m} dicts)."""
    from marvelmind_bridge.hedgehogs import parse_robot_hedgehogs
    value = rospy.get_param('~' + name, default)
    try:
        return parse_robot_hedgehogs(value)
    except ValueError as exc:
        raise ParameterError('parameter ~%s: %s' % (name, exc))
