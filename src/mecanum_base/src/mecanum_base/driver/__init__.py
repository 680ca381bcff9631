"""Motor-board line protocol and its serial link, without ROS."""
