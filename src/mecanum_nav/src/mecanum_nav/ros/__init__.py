"""ROS adapters of mecanum_nav: the nodes, parameter reading, diagnostics, message conversions and
marker messages. The only layer that imports rospy."""
