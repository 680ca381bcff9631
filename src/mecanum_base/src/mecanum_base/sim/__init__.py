"""Simulated wheel dynamics for sim_base, without ROS."""
