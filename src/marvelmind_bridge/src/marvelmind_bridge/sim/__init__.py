"""Simulated Marvelmind hedgehogs (TDMA timing, noise, dropouts, outliers) and pty-backed serial hedgehogs
for driver tests. No rospy."""
