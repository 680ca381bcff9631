"""Shared by every package of the stack: node settings, conversions (ROS-free) and rospy helpers (ros/)."""
