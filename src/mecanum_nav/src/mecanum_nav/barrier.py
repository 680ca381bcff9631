"""Discrete-time control barrier functions of the paper (section III-C), in numpy.

For the robot centre p and an obstacle at o with radius r_obs:
    h(p) = ||p - o||^2 - (r + r_obs + d_safe)^2          [m^2]
safe set h >= 0. Moving obstacles are predicted at constant velocity, o(k) = o + k Ts v. The one-step
D-CBF condition is h(x_{k+1}) >= (1 - gamma) h(x_k); with the decay-rate relaxation of Zeng, Li and
Sreenath (CDC 2021) it becomes h(x_{k+1}) >= w_k (1 - gamma) h(x_k), 0 <= w_k <= 1 (w_k > 1 would relax the row inside the safety
circle, where h < 0). With an uncertain obstacle velocity the safety radius grows along the horizon
(predicted_safety_radii).
"""
import numpy as np


def barrier(p, o, safety_radius):
    """h = ||p - o||^2 - safety_radius^2 (broadcasts over leading axes of p and o) [m^2]."""
    d = np.asarray(p, dtype=float)[..., :2] - np.asarray(o, dtype=float)[..., :2]
    return np.sum(d * d, axis=-1) - np.asarray(safety_radius, dtype=float) ** 2


def barrier_gradient(p, o):
    """dh/dp = 2 (p - o) [m]; the barrier does not depend on the heading."""
    return 2.0 * (np.asarray(p, dtype=float)[..., :2] - np.asarray(o, dtype=float)[..., :2])


def predict_obstacles(positions, velocities, Ts, n):
    """Constant-velocity prediction o_j(k) = o_j + k Ts v_j for k = 0..n-1: array (n, M, 2)."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
    k = np.arange(int(n), dtype=float)[:, None, None]
    return positions[None, :, :] + k * Ts * velocities[None, :, :]


def predicted_safety_radii(safety_radii, velocity_std, Ts, n, max_inflation):
    """Safety radius of every obstacle j at prediction steps k = 0..n-1, (n, M) [m]: the radius
    grows with the uncertainty of the constant-velocity prediction,
    r_k = r + min(velocity_std * k * Ts, max_inflation)."""
    radii = np.asarray(safety_radii, dtype=float).reshape(-1)
    std = np.asarray(velocity_std, dtype=float).reshape(-1)
    k = np.arange(int(n), dtype=float)[:, None]
    return radii[None, :] + np.minimum(std[None, :] * k * Ts, max_inflation)


def barrier_along(X, positions, velocities, safety_radii, Ts):
    """Barrier values h[k, j] (N+1, M) of every obstacle j along the states X (N+1, >=2);
    safety_radii per obstacle (M,) or per step and obstacle (N+1, M) (predicted_safety_radii)."""
    X = np.asarray(X, dtype=float)
    pred = predict_obstacles(positions, velocities, Ts, X.shape[0])
    radii = np.asarray(safety_radii, dtype=float)
    return barrier(X[:, None, :2], pred, radii if radii.ndim == 2 else radii[None, :])


def dcbf_residual(h, gamma, decay=None, horizon=None):
    """r[k, j] = h[k+1, j] - w[k, j] (1 - gamma) h[k, j] for k < horizon (default all N steps):
    the D-CBF condition holds where r >= 0. decay is w (horizon, M) or None (w = 1)."""
    h = np.asarray(h, dtype=float)
    K = h.shape[0] - 1 if horizon is None else int(horizon)
    factor = (1.0 - gamma) * (1.0 if decay is None else np.asarray(decay, dtype=float)[:K])
    return h[1:K + 1] - factor * h[:K]
