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
