"""MPC-DCBF navigation for a holonomic Mecanum robot (ROS-free core plus ROS node adapters)."""
