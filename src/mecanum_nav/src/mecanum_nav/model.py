"""Kinematic model of the holonomic Mecanum base (paper eq. 3), in numpy.

State x = (x, y, theta) in the map frame [m, m, rad]; input u = (v_long, v_lat, omega) in the body
frame [m/s, m/s, rad/s]. One step: x_{k+1} = x_k + Ts * R(theta_k) * u_k.
"""
import math

import numpy as np

# The stack's one angle wrap (scalars and arrays, into (-pi, pi]); re-exported for the core.
from mecanum_common.conversions import angle_difference, wrap_angle  # noqa: F401


def unwrap_relative(reference_angles, current_angle):
    """Unwrap a sequence of angles so that it starts within pi of current_angle and never jumps by
    more than pi between consecutive entries. Used for the reference heading before it enters the
    cost: a goal at pi reached from -pi + 0.01 then differs by 0.01 rad, not by 2 pi - 0.01."""
    ref = np.asarray(reference_angles, dtype=float).reshape(-1)
    if ref.size == 0:
        return ref.copy()
    steps = angle_difference(ref[1:], ref[:-1]) if ref.size > 1 else np.zeros(0)
    first = float(current_angle) + angle_difference(ref[0], current_angle)
    return first + np.concatenate(([0.0], np.cumsum(steps)))


def rotation(theta):
    """R(theta) of paper eq. 3: body-frame input (v_long, v_lat, omega) -> map-frame rates."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_to_world(theta, u):
    """Map-frame velocity (xdot, ydot, thetadot) of body-frame input u at heading theta."""
    return rotation(theta) @ np.asarray(u, dtype=float)


def world_to_body(theta, world_rates):
    """Inverse of body_to_world: body-frame input producing the map-frame rates."""
    return rotation(theta).T @ np.asarray(world_rates, dtype=float)


def euler_step(x, u, Ts):
    """One explicit-Euler step of paper eq. 3, x + Ts R(theta) u (numpy; the plant's 'euler'
    integration); the heading is not wrapped."""
    x = np.asarray(x, dtype=float)
    return x + Ts * (rotation(x[2]) @ np.asarray(u, dtype=float))


def step_kinematics(x, u, Ts):
    """One step of the controller's model (numpy; ``rollout`` of one input): paper eq. 3 with
    the displacement rotated by the step's midpoint heading (``step_heading``); the heading is
    not wrapped."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    return x + Ts * (rotation(step_heading(x[2], u[2], Ts)) @ u)


def step_heading(theta, omega, Ts):
    """The heading a control step's displacement is rotated by in the controller's model: the
    midpoint theta + omega Ts / 2 of the step. Paper eq. 3 discretised at the step's start
    (explicit Euler) mispredicts a robot that turns while it drives: its wheels follow an arc,
    and the chord of that arc is the displacement rotated by the midpoint heading (to within
    v Ts (omega Ts)^2 / 24, against v Ts omega Ts / 2 for Euler: 2 mm a step at the paper's
    limits, which the barrier's (1 - gamma) decay lets accumulate to centimetres). Works on
    floats, numpy arrays and CasADi symbols."""
    return theta + 0.5 * Ts * omega


def end_position(x0, U, Ts):
    """(x, y) of the last state of rollout(x0, U, Ts), on plain floats (equal to rollout's up to
    rounding; no arrays for the one point a caller needs)."""
    x, y, theta = float(x0[0]), float(x0[1]), float(x0[2])
    for v_long, v_lat, omega in np.asarray(U, dtype=float).reshape(-1, 3).tolist():
        phi = theta + 0.5 * Ts * omega
        c, s = math.cos(phi), math.sin(phi)
        x += Ts * (c * v_long - s * v_lat)
        y += Ts * (s * v_long + c * v_lat)
        theta += Ts * omega
    return x, y


def rollout(x0, U, Ts):
    """Predicted states (N+1, 3) of applying the inputs U (N, 3) from x0: the controller's model,
    paper eq. 3 with each step's displacement rotated by its midpoint heading (``step_heading``;
    vectorised; the heading is not wrapped)."""
    x0 = np.asarray(x0, dtype=float)
    U = np.asarray(U, dtype=float).reshape(-1, 3)
    theta = x0[2] + Ts * np.concatenate(([0.0], np.cumsum(U[:, 2])))
    phi = theta[:-1] + 0.5 * Ts * U[:, 2]
    c, s = np.cos(phi), np.sin(phi)
    dx = Ts * (c * U[:, 0] - s * U[:, 1])
    dy = Ts * (s * U[:, 0] + c * U[:, 1])
    X = np.empty((U.shape[0] + 1, 3))
    X[:, 0] = x0[0] + np.concatenate(([0.0], np.cumsum(dx)))
    X[:, 1] = x0[1] + np.concatenate(([0.0], np.cumsum(dy)))
    X[:, 2] = theta
    return X
