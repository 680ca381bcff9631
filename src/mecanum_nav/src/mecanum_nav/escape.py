"""Escape with foresight (issue 18): when a closing obstacle will capture the robot beyond what the
MPC horizon sees, pick the way out by the room it leaves, and hand the MPC a warm start along it.

The D-CBF MPC is local in time as well as in space: over its horizon (N Ts, 2 s) the linearised
barrier pushes the robot along the obstacle's own direction of travel, which near a wall or a
corner runs into the arena bound, where the arena rows and the barrier cannot both hold. This
module looks further ahead (``escape_lookahead_s``, 3.5 s by default) with a model simple enough
to evaluate a fan of escapes in a fraction of a millisecond (numpy only):

- every obstacle moves on at constant velocity, its safety radius r + robot_radius + d_safe
  grown as the controller grows it (``barrier.predicted_safety_radii``, capped at
  ``max_velocity_inflation``);
- the robot is *captured* at the first instant its centre is inside a safety radius (clearance
  below ``-CAPTURE_TOLERANCE_M``); the *time to capture* of a motion is that instant (the
  lookahead when it never is), its *room* the smallest clearance over the lookahead;
- the plan is the MPC's current plan (the shifted previous one), then standing still at its end;
- an escape is a straight line from the robot at the fastest speed the input set allows in that
  world direction (heading held), over ``ESCAPE_DIRECTIONS`` directions, either *inside* the
  arena (a motion that meets the arena bound slides along it, as the MPC's arena rows make it)
  or *leaving* it (the straight line, through the bound).

Trigger: a moving obstacle captures the plan within the lookahead (a quick bound first: no
obstacle can reach the robot within the lookahead at all -> no trigger, nothing else computed).

Priority of the arena bound vs an obstacle: the arena is a marked area, an obstacle is a person.
The escape stays inside the arena whenever an inside escape is free for the whole lookahead (or
gets as long as any leaving one); only when every inside escape is captured sooner than some
leaving one does the escape leave the arena (the one with the longest time to capture, least
excursion on ties). A person beats a painted line, the line beats nothing.

The escape is offered only when it is better than the plan: captured later by at least
``ESCAPE_GAIN_S``. The controller seeds the main solve with it
(``homotopy_candidates = 1``, the paper's controller) or solves it as a candidate topology of its
own and applies it when its solved plan is captured later than the chosen one
(``controller/mpc.py``).
"""
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from mecanum_nav.barrier import predicted_safety_radii
from mecanum_nav.model import rollout

ESCAPE_DIRECTIONS = 16
"""World directions of the escape fan, evenly spaced (every 22.5 deg) [-]."""
CAPTURE_TOLERANCE_M = 0.005
"""A motion is captured when its clearance to a safety circle falls below -this (the MPC keeps
the barrier to its tolerance, not exactly) [m]."""
ESCAPE_GAIN_S = 0.3
"""The escape is offered only when captured at least this much later than the plan [s]."""
ESCAPE_HYSTERESIS_S = 0.3
"""The escape direction of the previous step is kept while its time to capture is within this of
the best one's (no chatter between two near-equal ways out) [s]."""
MOVING_SPEED_M_S = 0.02
"""An obstacle slower than this is not closing: it never triggers an escape (it still takes
room) [m/s]."""


@dataclass
class Escape:
    """The outcome of ``EscapePlanner.plan``."""
    triggered: bool
    """A moving obstacle captures the current plan within the lookahead."""
    plan_capture_s: float
    """Time to capture of the current plan (then standing still) [s]; the lookahead if free."""
    U: Optional[np.ndarray] = None
    """The escape's warm start (N, 3) in the body frame, in the input set; None when no escape is
    better than the plan (or nothing triggered)."""
    direction: Optional[np.ndarray] = None
    """World unit direction (2,) of the escape."""
    capture_s: float = math.inf
    """Time to capture of the escape [s] (the lookahead if free)."""
    room_m: float = -math.inf
    """Smallest clearance of the escape over the lookahead [m]."""
    leaves_arena: bool = False
    """The escape crosses the arena bound (every inside escape was captured sooner)."""


def safety_radii(rows, settings, steps):
    """Safety radius of every obstacle at steps 0..steps, (steps + 1, M) [m], as the controller
    grows it. ``rows``: (M, >=7) obstacle rows (x, y, vx, vy, radius, enabled, velocity_std)."""
    rows = np.asarray(rows, dtype=float)
    return predicted_safety_radii(settings.robot_radius + settings.d_safe + rows[:, 4], rows[:, 6],
                                  settings.Ts, steps + 1, settings.max_velocity_inflation)


def obstacle_paths(rows, Ts, steps):
    """Centres (steps + 1, M, 2) of the obstacles at constant velocity."""
    rows = np.asarray(rows, dtype=float)
    k = np.arange(steps + 1, dtype=float)[:, None, None]
    return rows[None, :, 0:2] + k * Ts * rows[None, :, 2:4]


def capture(paths, centres, radii, Ts, mask=None):
    """(time to capture [s], room [m]) of robot paths (..., steps + 1, 2) against obstacle
    centres (steps + 1, M, 2) with safety radii (steps + 1, M). Time to capture: the first step
    k >= 1 whose clearance to an obstacle (``mask``: only those, e.g. the movers) is below
    -CAPTURE_TOLERANCE_M, times Ts; steps * Ts when none is. Room: the smallest clearance over
    steps 1..steps to every obstacle (+inf without obstacles)."""
    paths = np.asarray(paths, dtype=float)
    steps = paths.shape[-2] - 1
    shape = paths.shape[:-2]
    if centres.shape[1] == 0:
        return np.full(shape, steps * Ts), np.full(shape, math.inf)
    gap = paths[..., :, None, :] - centres
    clearance = np.sqrt(np.sum(gap * gap, axis=-1)) - radii      # (..., steps + 1, M)
    clearance = clearance[..., 1:, :]
    room = np.min(clearance, axis=(-2, -1))
    counted = clearance if mask is None else np.where(mask, clearance, math.inf)
    captured = np.min(counted, axis=-1) < -CAPTURE_TOLERANCE_M   # (..., steps)
    first = np.where(captured.any(axis=-1), np.argmax(captured, axis=-1) + 1, steps)
    return first * Ts, room


def positions_of_plan(state, U, Ts, steps):
    """Robot centres (steps + 1, 2) along the plan U (rolled out on the controller's model), then
    standing still at its end."""
    X = rollout(state, U, Ts)[:, :2]
    if X.shape[0] >= steps + 1:
        return X[:steps + 1]
    return np.vstack([X, np.repeat(X[-1:], steps + 1 - X.shape[0], axis=0)])


def fan_paths(state, settings, steps, directions=ESCAPE_DIRECTIONS):
    """The escape fan: world unit directions (D, 2) and, per direction, the robot centres
    (2, D, steps + 1, 2) at the fastest speed the input set allows in it (heading held): [0]
    inside the arena (sliding along its bound), [1] leaving it (straight)."""
    angles = np.arange(directions) * (2.0 * math.pi / directions)
    world = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    c, s = math.cos(state[2]), math.sin(state[2])
    body = np.stack([c * world[:, 0] + s * world[:, 1], -s * world[:, 0] + c * world[:, 1],
                     np.zeros(directions)], axis=1)
    body = settings.fit_inputs(body * 1.0e3)            # the input set's edge in each direction
    speed = np.hypot(body[:, 0], body[:, 1])
    k = np.arange(steps + 1, dtype=float)[None, :, None]
    straight = state[None, None, :2] + k * settings.Ts * (speed[:, None] * world)[:, None, :]
    x_min, x_max, y_min, y_max = settings.arena
    inside = straight.copy()
    # Sliding along the bound: the motion's component into the bound stops there (the arena is
    # a rectangle, so clipping each coordinate is exactly that); a robot already outside is
    # not pulled back (its coordinate only stops growing outward).
    start = np.asarray(state[:2], dtype=float)
    low = np.minimum([x_min, y_min], start)
    high = np.maximum([x_max, y_max], start)
    inside = np.clip(inside, low, high)
    return world, np.stack([inside, straight])


def arena_excursion(paths, arena):
    """Largest distance (...,) of the paths (..., T, 2) outside the arena [m]."""
    x_min, x_max, y_min, y_max = arena
    out = np.maximum.reduce([x_min - paths[..., 0], paths[..., 0] - x_max,
                             y_min - paths[..., 1], paths[..., 1] - y_max])
    return np.maximum(np.max(out, axis=-1), 0.0)


def guess_along(state, path, settings, N):
    """Body-frame inputs (N, 3) that follow the first N steps of ``path`` (T, 2) with the heading
    held, each scaled into the input set."""
    path = np.asarray(path, dtype=float)
    if path.shape[0] < N + 1:
        path = np.vstack([path, np.repeat(path[-1:], N + 1 - path.shape[0], axis=0)])
    world = np.diff(path[:N + 1], axis=0) / settings.Ts
    c, s = math.cos(state[2]), math.sin(state[2])
    U = np.stack([c * world[:, 0] + s * world[:, 1], -s * world[:, 0] + c * world[:, 1],
                  np.zeros(N)], axis=1)
    return settings.fit_inputs(U)


class EscapePlanner(object):
    """The escape decision of one controller, with the direction it chose last (hysteresis)."""

    def __init__(self):
        self.reset()

    def reset(self):
        self._direction = None

    @staticmethod
    def lookahead_steps(settings):
        """The lookahead in controller steps (at least N + 1)."""
        return max(int(math.ceil(settings.escape_lookahead_s / settings.Ts - 1e-9)),
                   settings.N + 1)

    def plan_capture(self, state, U, rows, settings, movers=None):
        """Time to capture [s] of plan U (N, 3) from state (then standing still) by the movers."""
        steps = self.lookahead_steps(settings)
        rows = np.asarray(rows, dtype=float)
        if rows.size == 0:
            return steps * settings.Ts
        mask = _mover_mask(rows, movers)
        if not mask.any():
            return steps * settings.Ts
        path = positions_of_plan(state, U, settings.Ts, steps)
        t, _ = capture(path, obstacle_paths(rows, settings.Ts, steps),
                       safety_radii(rows, settings, steps), settings.Ts, mask)
        return float(t)

    def plan(self, state, U_plan, rows, settings, movers=None):
        """The escape decision (``Escape``) at ``state`` (3,) with the current plan U_plan
        (N, 3) among obstacle rows (M, >=7) (x, y, vx, vy, radius, enabled, velocity_std) with
        ``settings`` (ControllerSettings: Ts, N, the input set, the arena, radii,
        escape_lookahead_s). ``movers``: a boolean mask (M,) of the obstacles that may trigger
        (default: those moving at MOVING_SPEED_M_S or more); every obstacle takes room."""
        s = settings
        state = np.asarray(state, dtype=float)
        steps = self.lookahead_steps(s)
        lookahead = steps * s.Ts
        rows = np.asarray(rows, dtype=float)
        if rows.size == 0:
            self._direction = None
            return Escape(False, lookahead)
        mask = _mover_mask(rows, movers)
        radii = safety_radii(rows, s, steps)
        # Quick test: a mover that cannot reach the robot's reach within the lookahead.
        reach = max(s.input_bounds[0], s.input_bounds[1]) * math.sqrt(2.0) * lookahead
        distance = np.hypot(rows[:, 0] - state[0], rows[:, 1] - state[1])
        speed = np.hypot(rows[:, 2], rows[:, 3])
        near = mask & (distance - radii[-1] - speed * lookahead - reach < 0.0)
        if not near.any():
            self._direction = None
            return Escape(False, lookahead)
        centres = obstacle_paths(rows, s.Ts, steps)
        plan_t, plan_room = capture(positions_of_plan(state, U_plan, s.Ts, steps), centres,
                                    radii, s.Ts, mask)
        plan_t, plan_room = float(plan_t), float(plan_room)
        if plan_t >= lookahead:
            self._direction = None
            return Escape(False, plan_t)
        world, paths = fan_paths(state, s, steps)
        t, room = capture(paths, centres, radii, s.Ts)          # (2, D): every obstacle counts
        excursion = arena_excursion(paths[1], s.arena)
        # The arena rule (module docstring): inside unless leaving is captured later.
        inside_best = _best(t[0], room[0])
        leave_order = np.lexsort((excursion, -room[1], -np.round(t[1] / s.Ts)))
        leave_best = int(leave_order[0])
        if t[1][leave_best] > t[0][inside_best] + 1e-9 and t[0][inside_best] < lookahead:
            variant, index = 1, leave_best
        else:
            variant, index = 0, inside_best
        # Hysteresis: keep last step's direction while it is nearly as good.
        if self._direction is not None:
            previous = int(np.argmax(world @ self._direction))
            if t[variant][previous] >= t[variant][index] - ESCAPE_HYSTERESIS_S and (
                    t[variant][previous] > plan_t + ESCAPE_GAIN_S):
                index = previous
        esc_t, esc_room = float(t[variant][index]), float(room[variant][index])
        better = esc_t >= plan_t + ESCAPE_GAIN_S
        if not better:
            self._direction = None
            return Escape(True, plan_t, capture_s=esc_t, room_m=esc_room)
        self._direction = world[index]
        return Escape(True, plan_t, U=guess_along(state, paths[variant][index], s, s.N),
                      direction=world[index].copy(), capture_s=esc_t, room_m=esc_room,
                      leaves_arena=bool(variant == 1 and excursion[index] > 1e-9))


def mover_mask(rows, obstacles):
    """The obstacles (M,) that may trigger an escape: not static (``is_static``, default False)
    and moving at MOVING_SPEED_M_S or more; ``rows`` (M, >=4) their (x, y, vx, vy, ...)."""
    rows = np.asarray(rows, dtype=float)
    if rows.size == 0:
        return np.zeros(0, dtype=bool)
    moving = np.array([not getattr(ob, 'is_static', False) for ob in obstacles], dtype=bool)
    return moving & (np.hypot(rows[:, 2], rows[:, 3]) >= MOVING_SPEED_M_S)


def _mover_mask(rows, movers):
    rows = np.asarray(rows, dtype=float)
    if movers is not None:
        return np.asarray(movers, dtype=bool).reshape(-1)
    if rows.size == 0:
        return np.zeros(0, dtype=bool)
    return np.hypot(rows[:, 2], rows[:, 3]) >= MOVING_SPEED_M_S


def _best(t, room):
    """Index of the best option: longest time to capture, then most room."""
    return int(np.lexsort((-room, -np.round(t / 1e-6)))[0])


__all__ = ['Escape', 'EscapePlanner', 'ESCAPE_DIRECTIONS', 'CAPTURE_TOLERANCE_M', 'ESCAPE_GAIN_S',
           'ESCAPE_HYSTERESIS_S', 'MOVING_SPEED_M_S', 'capture', 'mover_mask', 'fan_paths', 'guess_along',
           'positions_of_plan', 'safety_radii', 'obstacle_paths', 'arena_excursion']
