"""Mecanum base: body twist <-> four wheel speeds, base node, simulated base, motor-board driver."""
