"""Helpers for the stack's rostests (test code only; no node imports this)."""
import subprocess


def run_node(package, executable, node_name, args=(), timeout_s=60.0):
    """Run ``rosrun package executable __name:=node_name args`` to its end against the test's
    ROS master (a node that should refuse to start); returns (exit code, stdout + stderr)."""
    proc = subprocess.run(['rosrun', package, executable, '__name:=' + node_name] + list(args),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout_s,
                          universal_newlines=True)
    return proc.returncode, proc.stdout
