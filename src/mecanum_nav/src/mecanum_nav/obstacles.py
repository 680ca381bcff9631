"""Obstacle state shared by the controller, the tracker, scenarios and the simulator (plain data)."""
import math
from dataclasses import dataclass


@dataclass
class ObstacleState:
    """A circular obstacle in the map frame: centre x, y [m], velocity vx, vy [m/s] (constant over
    the horizon), radius [m], id (e.g. the hedgehog address), is_static, velocity_std [m/s]:
    the standard deviation of the velocity estimate along its worst axis (0 = exactly known), with
    which the controller grows the radius it predicts k steps ahead, and age [s]: how old its last
    position fix was at the report's stamp (0: fresh or not known)."""
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    radius: float = 0.05
    id: int = 0
    is_static: bool = True
    velocity_std: float = 0.0
    age: float = 0.0


def largest_eigenvalue(covariance):
    """Largest eigenvalue of the symmetric part of a row-major 2 x 2 matrix (xx, xy, yx, yy), in
    closed form: (a + d) / 2 + sqrt(((a - d) / 2)^2 + b^2) with b the mean of the off-diagonals.
    NaN when an entry is not finite or there are not four entries."""
    try:
        a, b1, b2, d = (float(v) for v in covariance)
    except (TypeError, ValueError):
        return math.nan
    b = 0.5 * (b1 + b2)
    if not all(math.isfinite(v) for v in (a, b, d)):
        return math.nan
    return 0.5 * (a + d) + math.hypot(0.5 * (a - d), b)


def worst_axis_std(covariance):
    """Standard deviation along the worst axis of a row-major 2 x 2 covariance [xx, xy, yx, yy]
    (e.g. Obstacle.velocity_covariance, m^2/s^2 -> m/s): the square root of its largest
    eigenvalue. A non-finite or ill-formed covariance gives NaN (the caller rejects it); a
    slightly negative eigenvalue from rounding counts as 0."""
    largest = largest_eigenvalue(covariance)
    return math.nan if math.isnan(largest) else math.sqrt(max(largest, 0.0))


def reported_obstacle(obstacle_id, x, y, vx, vy, radius, effective_radius, is_static,
                      velocity_covariance, age=0.0):
    """The ObstacleState an obstacle tracker's obstacle (an /obstacles entry) stands for: radius
    the larger of its effective (inflated) and physical radius, velocity_std the worst-axis std
    of its velocity covariance (0 for a static one; NaN for a malformed covariance, which the
    caller handles); ``age`` [s] of its last fix (negative counts as 0)."""
    return ObstacleState(
        x=x, y=y, vx=vx, vy=vy, radius=max(effective_radius, radius), id=int(obstacle_id),
        is_static=bool(is_static),
        velocity_std=0.0 if is_static else worst_axis_std(velocity_covariance),
        age=max(float(age), 0.0))

