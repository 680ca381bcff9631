"""Obstacle state shared by the controller, the tracker, scenarios and the simulator (plain data)."""
import math
from dataclasses import dataclass

import numpy as np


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


def worst_axis_std(covariance):
    """Standard deviation along the worst axis of a row-major 2 x 2 covariance [xx, xy, yx, yy]
    (e.g. Obstacle.velocity_covariance, m^2/s^2 -> m/s): the square root of its largest
    eigenvalue. A non-finite or ill-formed covariance gives NaN (the caller rejects it); a
    slightly negative eigenvalue from rounding counts as 0."""
    values = np.asarray(covariance, dtype=float).reshape(-1)
    if values.shape != (4,) or not np.all(np.isfinite(values)):
        return math.nan
    matrix = values.reshape(2, 2)
    largest = float(np.max(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))))
    return math.sqrt(max(largest, 0.0))
