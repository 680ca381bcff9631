"""Marvelmind serial protocol (framing, CRC, packet decoding and encoding), without ROS."""
