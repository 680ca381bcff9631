"""ROS adapters of mecanum_base: base_node, motor_driver, sim_base and parameter reading.
The only layer that imports rospy."""
