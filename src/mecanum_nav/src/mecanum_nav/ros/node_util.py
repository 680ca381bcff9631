"""Legacy rospy helpers (validated parameters, hand-built diagnostics, timer), kept only for
obstacle_tracker_node until it moves to the shared pattern (mecanum_common.settings,
mecanum_common.ros.node: read_settings, make_updater, guarded_timer); delete this module then.
mpc_dcbf, mission_monitor and sim_obstacles no longer use it."""
import math
import sys

import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue


class ParameterError(ValueError):
    """A parameter failed validation; the message names parameter, value and accepted range."""


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(float(value))


def param(name, default, kind=float, check=None, accepted=''):
    """Read private parameter ``~name`` and validate it once.

    ``kind`` float/int/bool/str/list/dict; ``check(value) -> bool`` with its human description in
    ``accepted`` (e.g. "> 0 s"). Raises ParameterError.
    """
    value = rospy.get_param('~' + name, default)
    full = rospy.resolve_name('~' + name)
    if kind is float:
        if not _is_number(value):
            raise ParameterError('parameter %s = %r is invalid: accepted a finite number %s'
                                 % (full, value, accepted))
        value = float(value)
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError('parameter %s = %r is invalid: accepted an integer %s'
                                 % (full, value, accepted))
    elif kind is bool:
        if not isinstance(value, bool):
            raise ParameterError('parameter %s = %r is invalid: accepted true or false'
                                 % (full, value))
    elif kind is str:
        if not isinstance(value, str):
            raise ParameterError('parameter %s = %r is invalid: accepted a string %s'
                                 % (full, value, accepted))
    elif kind is list:
        if not isinstance(value, (list, tuple)):
            raise ParameterError('parameter %s = %r is invalid: accepted a list %s'
                                 % (full, value, accepted))
        value = list(value)
    if check is not None and not check(value):
        raise ParameterError('parameter %s = %r is invalid: accepted %s' % (full, value, accepted))
    return value


def exit_on_parameter_error(node_name, error):
    rospy.logfatal('%s: %s', node_name, error)
    sys.stderr.write('%s: %s\n' % (node_name, error))
    sys.exit(2)


def diagnostic(name, level, message, hardware_id='', **values):
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    return status


def publish_diagnostics(publisher, statuses, stamp=None):
    array = DiagnosticArray()
    array.header.stamp = stamp if stamp is not None else rospy.Time.now()
    array.status = list(statuses)
    publisher.publish(array)


OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def guarded_timer(period_s, step, node_name):
    """rospy.Timer calling step(event) every period_s [s]; an exception in step is logged
    (throttled) instead of silently ending the timer's thread, and the timer keeps ticking."""
    def on_timer(event):
        try:
            step(event)
        except Exception as error:   # noqa: BLE001 - any failure must not stop the node's loop
            rospy.logerr_throttle(5.0, '%s: timer step failed: %r' % (node_name, error))
    return rospy.Timer(rospy.Duration(period_s), on_timer)
