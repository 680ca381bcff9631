"""Start-up parameter reading for the mecanum_base nodes: typed, range-checked, failing by name.

``main()`` of each node reads every parameter once through these helpers; a bad value raises
ParameterError naming the parameter, the value and the accepted range, and the node exits
with that message instead of running with a silently fixed value.
"""
import math

import rospy

from mecanum_base.kinematics import MecanumGeometry


class ParameterError(ValueError):
    pass


def _name(name):
    return rospy.resolve_name('~' + name)


def get_float(name, default, low=None, high=None, low_inclusive=True):
    raw = rospy.get_param('~' + name, default)
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
        raise ParameterError('parameter %s = %r: must be a finite number' % (_name(name), raw))
    value = float(raw)
    too_low = low is not None and (value < low if low_inclusive else value <= low)
    too_high = high is not None and value > high
    if too_low or too_high:
        raise ParameterError('parameter %s = %r: accepted range %s%s, %s' % (
            _name(name), raw, '[' if low_inclusive else '(',
            '-inf' if low is None else '%g' % low, 'inf)' if high is None else '%g]' % high))
    return value


def get_int(name, default, low=None, high=None):
    raw = rospy.get_param('~' + name, default)
    if isinstance(raw, bool) or not isinstance(raw, int):
        raise ParameterError('parameter %s = %r: must be an integer' % (_name(name), raw))
    if (low is not None and raw < low) or (high is not None and raw > high):
        raise ParameterError('parameter %s = %r: accepted range [%s, %s]' % (
            _name(name), raw, low, high))
    return raw


def get_bool(name, default):
    raw = rospy.get_param('~' + name, default)
    if not isinstance(raw, bool):
        raise ParameterError('parameter %s = %r: must be true or false' % (_name(name), raw))
    return raw


def get_str(name, default, allow_empty=False):
    raw = rospy.get_param('~' + name, default)
    if not isinstance(raw, str) or (not allow_empty and not raw):
        raise ParameterError('parameter %s = %r: must be a non-empty string' % (_name(name), raw))
    return raw


def get_geometry(with_directions=False) -> MecanumGeometry:
    """Geometry from ~wheel_radius_m, ~half_wheelbase_m, ~half_track_m, ~max_wheel_speed_rad_s,
    ~max_wheel_accel_rad_s2 (and ~wheel_directions for the motor driver)."""
    defaults = MecanumGeometry()
    values = {
        'wheel_radius_m': get_float('wheel_radius_m', defaults.wheel_radius_m, 0.0,
                                    low_inclusive=False),
        'half_wheelbase_m': get_float('half_wheelbase_m', defaults.half_wheelbase_m, 0.0,
                                      low_inclusive=False),
        'half_track_m': get_float('half_track_m', defaults.half_track_m, 0.0,
                                  low_inclusive=False),
        'max_wheel_speed_rad_s': get_float('max_wheel_speed_rad_s',
                                           defaults.max_wheel_speed_rad_s, 0.0,
                                           low_inclusive=False),
        'max_wheel_accel_rad_s2': get_float('max_wheel_accel_rad_s2',
                                            defaults.max_wheel_accel_rad_s2, 0.0),
    }
    if with_directions:
        values['wheel_directions'] = rospy.get_param('~wheel_directions',
                                                     list(defaults.wheel_directions))
    try:
        return MecanumGeometry(**values).validate()
    except ValueError as exc:
        raise ParameterError('parameter %s/%s' % (rospy.get_name(), exc)) from None


def fail(exc):
    """Log a start-up parameter error and exit the node with it."""
    rospy.logfatal(str(exc))
    raise SystemExit('%s: %s' % (rospy.get_name(), exc))
