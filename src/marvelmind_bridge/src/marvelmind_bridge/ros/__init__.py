"""ROS adapters of marvelmind_bridge: hedge_bridge, hedge_serial and sim_hedgehogs nodes and their
parameter reading. The only layer that imports rospy."""
