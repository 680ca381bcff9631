"""rospy helpers of the stack: read a node's settings once, diagnostics, guarded timers. The only layer
of mecanum_common that imports rospy."""
