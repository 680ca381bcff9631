"""rospy side of the settings pattern and the other helpers every node of the stack uses.

- :func:`read_settings`: a node's settings dataclass from its private parameters (``~``), read
  once at start-up; a bad value ends the node with the parameter's name, value and accepted
  range (log and stderr) and exit code ``PARAMETER_EXIT_CODE``.
- :func:`make_updater`: a ``diagnostic_updater.Updater`` with the node's hardware id.
- :func:`guarded_timer`: a ``rospy.Timer`` whose callback cannot end the timer by raising.
"""
import sys

import diagnostic_updater
import rospy

from mecanum_common.settings import PARAMETER_EXIT_CODE, ParameterError


def private_parameters():
    """Every private parameter of this node as a mapping (``{}`` when there are none)."""
    try:
        values = rospy.get_param('~')
    except KeyError:
        return {}
    return values if isinstance(values, dict) else {}


def read_settings(settings_class, overrides=None):
    """``settings_class.from_dict`` over this node's private parameters (plus ``overrides``).

    On ParameterError the node logs the message as FATAL, writes it to stderr and exits with
    PARAMETER_EXIT_CODE: a node never runs with a silently corrected value.
    """
    values = private_parameters()
    values.update(overrides or {})
    try:
        return settings_class.from_dict(values, namespace=rospy.get_name() + '/')
    except ParameterError as error:
        exit_on_parameter_error(error)


def exit_on_parameter_error(error):
    """Log a ParameterError (or a message) as FATAL and exit with PARAMETER_EXIT_CODE."""
    rospy.logfatal('%s: %s', rospy.get_name(), error)
    sys.stderr.write('%s: %s\n' % (rospy.get_name(), error))
    sys.exit(PARAMETER_EXIT_CODE)


def make_updater(hardware_id, period_s=1.0):
    """A diagnostic_updater.Updater for this node, publishing every ``period_s`` [s] from
    :meth:`Updater.update` calls (the nodes call it from their loop or a timer).

    The Updater of ROS 1 (Debian's diagnostic_updater) takes no period argument and re-reads its
    period from ``~diagnostic_period`` (default 1 s); a node that needs another rate calls
    ``force_update()`` from a timer of its own period instead.
    """
    try:
        updater = diagnostic_updater.Updater(period=period_s)
    except TypeError:
        updater = diagnostic_updater.Updater()
        updater.period = period_s
    updater.setHardwareID(hardware_id)
    return updater


def guarded_timer(period_s, step, name=None):
    """rospy.Timer calling ``step(event)`` every ``period_s`` [s]. An exception in ``step`` is
    logged (throttled) instead of silently ending the timer's thread; the timer keeps ticking."""
    label = name or rospy.get_name()

    def on_timer(event):
        try:
            step(event)
        except Exception as error:   # noqa: BLE001 - any failure must not stop the node's loop
            rospy.logerr_throttle(5.0, '%s: timer step failed: %r' % (label, error))
    return rospy.Timer(rospy.Duration(period_s), on_timer)


__all__ = ['read_settings', 'exit_on_parameter_error', 'private_parameters', 'make_updater',
           'guarded_timer']
