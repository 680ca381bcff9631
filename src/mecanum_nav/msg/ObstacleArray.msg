# All obstacles the controller must respect, at one instant.
# header.stamp: the time the positions refer to; header.frame_id: frame of every position and
# velocity (normally "map").
std_msgs/Header header
Obstacle[] obstacles
