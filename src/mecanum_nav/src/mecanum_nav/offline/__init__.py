"""Offline tools: closed-loop simulator, run log, metrics, figures, benchmark, command-line entry points.
The only layer that imports matplotlib; no rospy."""
