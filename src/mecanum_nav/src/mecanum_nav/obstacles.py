"""Obstacle state shared by the controller, the tracker, scenarios and the simulator (plain data)."""
from dataclasses import dataclass


@dataclass
class ObstacleState:
    """A circular obstacle in the map frame: centre x, y [m], velocity vx, vy [m/s] (constant over
    the horizon), radius [m], id (e.g. the hedgehog address), is_static, and velocity_std [m/s]:
    the standard deviation of the velocity estimate along its worst axis (0 = exactly known), with
    which the controller grows the radius it predicts k steps ahead."""
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    radius: float = 0.05
    id: int = 0
    is_static: bool = True
    velocity_std: float = 0.0
