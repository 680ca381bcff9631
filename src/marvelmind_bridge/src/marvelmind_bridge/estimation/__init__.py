"""Estimation from Marvelmind fixes: sample validation, device-clock sync, the robot EKF, hedgehog tracks,
heading from motion, and the ingest pipeline that ties them together. No rospy."""
