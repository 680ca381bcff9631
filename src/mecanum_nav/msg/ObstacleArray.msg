# All obstacles the controller must respect, at one instant.
# header.stamp: the time the positions refer to; header.frame_id: frame of every position and
# velocity (normally "map").
std_msgs/Header header
Obstacle[] obstacles

# Configured obstacle hedgehog addresses that have never reported a fix (no position known, so
# no entry in obstacles); mpc_dcbf holds while any is listed (~require_every_obstacle_seen).
uint32[] never_reported
