"""rospy side of the settings pattern and the other helpers every node of the stack uses.

- :func:`read_settings`: a node's settings dataclass from its private parameters (``~``), read
  once at start-up; a bad value ends the node with the parameter's name, value and accepted
  range (log and stderr) and exit code ``PARAMETER_EXIT_CODE``.
- :func:`make_updater`: a ``diagnostic_updater.Updater`` with the node's hardware id.
- :func:`guarded_timer`: a ``rospy.Timer`` whose callback cannot end the timer by raising.
- :func:`run_renamed_executable`: an executable's old name kept for one release, with a warning.
"""
import sys
import threading
import time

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
    return or_exit(settings_class.from_dict, values, namespace=rospy.get_name() + '/')


def or_exit(function, *args, **kwargs):
    """``function(*args, **kwargs)``, or, when it raises ParameterError (a start-up check of a
    parameter: settings, the scenario a parameter names, ...), the node's exit as in
    read_settings."""
    try:
        return function(*args, **kwargs)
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

    ``diagnostic_period`` is in ``mecanum_common.settings.LIBRARY_KEYS``: never an unknown key."""
    # Updater() takes no period: it re-reads ~diagnostic_period (default 1 s) every 0.25 s, so the
    # period is set there unless the user already set one.
    updater = diagnostic_updater.Updater()
    if not rospy.has_param('~diagnostic_period'):
        rospy.set_param('~diagnostic_period', float(period_s))
    updater.period = float(rospy.get_param('~diagnostic_period'))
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


def run_renamed_executable(package, old_name, new_name, main):
    """Run ``main`` (the node's entry point) for an executable called by its deprecated name.

    The warning goes to stderr at once and to /rosout as soon as ``main`` has initialised the
    node, so it shows in the terminal and in the node's log whatever ``output=`` says.
    """
    text = ('executable %s/%s is deprecated and will be removed in the next release: use %s/%s '
            '(same node, parameters and topics; rename type="%s" in your launch files).'
            % (package, old_name, package, new_name, new_name))
    sys.stderr.write('[WARN] %s\n' % text)

    def warn_once_initialised():
        while not rospy.core.is_initialized():
            if rospy.is_shutdown():
                return
            time.sleep(0.05)
        rospy.logwarn(text)
    threading.Thread(target=warn_once_initialised, name='deprecation_warning',
                     daemon=True).start()
    main()


__all__ = ['read_settings', 'or_exit', 'exit_on_parameter_error', 'private_parameters', 'make_updater',
           'guarded_timer', 'run_renamed_executable']
