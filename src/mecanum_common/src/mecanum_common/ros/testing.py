"""Helpers for the stack's rostests (test code only; no node imports this)."""
import math
import subprocess
import threading
import time

import numpy as np
import rospy


def run_node(package, executable, node_name, args=(), timeout_s=60.0):
    """Run ``rosrun package executable __name:=node_name args`` to its end against the test's
    ROS master (a node that should refuse to start); returns (exit code, stdout + stderr)."""
    proc = subprocess.run(['rosrun', package, executable, '__name:=' + node_name] + list(args),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout_s,
                          universal_newlines=True)
    return proc.returncode, proc.stdout


def wall_wait(predicate, timeout_s, poll_s=0.05):
    """Wait in wall time (simulated time may run at any speed) until ``predicate()`` is true;
    False after ``timeout_s`` or at shutdown."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not rospy.is_shutdown():
        if predicate():
            return True
        time.sleep(poll_s)
    return False


class CommandedRobot:
    """A kinematic robot for node-level tests: x_{k+1} = x_k + dt R(theta) u with u the latest
    /cmd_vel (geometry_msgs/Twist), guarded by ``lock``; counts non-zero commands."""

    def __init__(self, start):
        self.lock = threading.Lock()
        self.state = np.array(start, dtype=float)
        self.u = np.zeros(3)
        self.nonzero_cmds = 0

    def on_cmd(self, msg):
        with self.lock:
            self.u = np.array([msg.linear.x, msg.linear.y, msg.angular.z])
            if np.any(np.abs(self.u) > 1e-9):
                self.nonzero_cmds += 1

    def integrate(self, dt):
        """Advance the state by dt [s] (call with ``lock`` held)."""
        c, s = math.cos(self.state[2]), math.sin(self.state[2])
        v_long, v_lat, omega = self.u
        self.state = self.state + dt * np.array([c * v_long - s * v_lat, s * v_long + c * v_lat,
                                                 omega])


class MotorDriverOutputs:
    """What motor_driver publishes, each entry with its monotonic receive time: ``states``
    (/wheel_states), ``diagnostics`` (its 'motor board' statuses), ``logs`` (its /rosout lines);
    guarded by ``lock``."""

    def __init__(self, node_name='/motor_driver'):
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Log
        from sensor_msgs.msg import JointState
        self.lock = threading.Lock()
        self.states, self.diagnostics, self.logs = [], [], []
        self.node_name = node_name
        rospy.Subscriber('/wheel_states', JointState, self._on_states)
        rospy.Subscriber('/diagnostics', DiagnosticArray, self._on_diagnostics)
        rospy.Subscriber('/rosout', Log, self._on_log)

    def _on_states(self, msg):
        with self.lock:
            self.states.append((time.monotonic(), msg))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if 'motor board' in status.name:
                with self.lock:
                    self.diagnostics.append((time.monotonic(), status))

    def _on_log(self, msg):
        if msg.name == self.node_name:
            with self.lock:
                self.logs.append((time.monotonic(), msg))


def ros_time_wait(predicate, timeout_s, poll_s=0.05):
    """Wait in ROS time (follows a simulated /clock) until ``predicate()`` is true; False after
    ``timeout_s``."""
    deadline = rospy.Time.now() + rospy.Duration(timeout_s)
    while rospy.Time.now() < deadline:
        if predicate():
            return True
        rospy.sleep(poll_s)
    return False
