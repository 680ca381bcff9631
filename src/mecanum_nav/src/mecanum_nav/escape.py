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
  below ``-CAPTURE_TOLERANCE_M``), or, for an obstacle whose safety circle it is inside already
  (a margin violation: localisation noise, an obstacle that appeared close), deeper inside than
  now; the *time to capture* of a motion is that instant (the lookahead when it never is), its
  *room* the smallest clearance over the lookahead;
- the plan is the MPC's current plan (the shifted previous one), then standing still at its end;
- an escape is a straight line from the robot at the fastest speed the input set allows in that
  world direction (heading held), over ``ESCAPE_DIRECTIONS`` directions, either *inside* the
  arena (a motion that meets the arena bound slides along it, as the MPC's arena rows make it)
  or *leaving* it (the straight line, through the bound).

Trigger (cornered): a moving obstacle captures the plan within the lookahead, and so does the
barrier's own way out, straight away from the nearest closing mover at full speed inside the
arena (where the linearised barrier points: when that is free the MPC's own yield suffices, e.g.
a slow walker onto a parked robot in open room). A quick bound first: no obstacle can reach the
robot within the lookahead at all -> no trigger, nothing else computed.

Priority of the arena bound vs an obstacle: the arena is a marked area, an obstacle is a person.
The escape stays inside the arena unless every inside escape comes into contact with an obstacle
within the lookahead (its centre within robot radius + obstacle radius: no d_safe, no growth)
and a leaving one is better (``better``) than the best inside one; then it leaves (least
excursion among equals). The safety margin d_safe alone never takes the robot out of the arena;
contact with a person does. A person beats a painted line, the line beats nothing.

Escapes are compared by (time to capture, room): a motion captured a whole ``CAPTURE_BUCKET_S``
later is better; in the same bucket, the one with ``ROOM_GAIN_M`` more room (``better``). The
escape is offered only when it is better than the plan. The controller seeds the main solve with
it (``homotopy_candidates = 1``, the paper's controller) or solves it as a candidate topology of
its own and applies it when its solved plan is better than the chosen one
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
CAPTURE_BUCKET_S = 0.5
"""Times to capture are compared in buckets of this: within one, the room decides (a capture in
0.1 s or in 0.3 s is the same emergency; then how deep it goes matters) [s]."""
ROOM_GAIN_M = 0.02
"""In the same capture bucket, a motion leaves more room than another only by at least this
(the escape must beat the plan by it; the previous escape direction is kept unless another
beats it by it) [m]."""
MOVING_SPEED_M_S = 0.065
"""An obstacle slower than this (a quarter of the paper's v_max, 0.26 m/s) cannot corner the
robot: the MPC out-walks it once it yields, so it never triggers an escape (it still takes room).
A 0.04 m/s walker ahead between the robot and a post triggered escapes that tripled the time to
pass it [m/s]."""
TRUSTED_VELOCITY_STD_M_S = 0.1
"""An obstacle whose velocity estimate is less certain than this (a new track: the tracker's
first fixes give a 0.04 m/s walker 1.3 m/s) does not trigger an escape either; its grown safety
radius still takes room, and the barrier still acts on it [m/s]."""


@dataclass
class Escape:
    """The outcome of ``EscapePlanner.plan``."""
    triggered: bool
    """Cornered: a moving obstacle captures the current plan within the lookahead, and the
    barrier's own way out (straight away from the nearest closing mover) too."""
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
    min(0, its clearance at step 0) - CAPTURE_TOLERANCE_M, times Ts; steps * Ts when none is. Room: the smallest clearance over
    steps 1..steps to every obstacle (+inf without obstacles)."""
    paths = np.asarray(paths, dtype=float)
    steps = paths.shape[-2] - 1
    shape = paths.shape[:-2]
    if centres.shape[1] == 0:
        return np.full(shape, steps * Ts), np.full(shape, math.inf)
    gap = paths[..., :, None, :] - centres
    clearance = np.sqrt(np.sum(gap * gap, axis=-1)) - radii      # (..., steps + 1, M)
    limit = np.minimum(clearance[..., :1, :], 0.0) - CAPTURE_TOLERANCE_M
    clearance = clearance[..., 1:, :]
    room = np.min(clearance, axis=(-2, -1))
    below = clearance < limit
    if mask is not None:
        below = below & mask
    captured = below.any(axis=-1)                                 # (..., steps)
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
    inside the arena (sliding along its bound), [1] leaving it (straight). ``directions``: how
    many, evenly spaced from +x, or the world unit directions (D, 2) themselves."""
    if np.ndim(directions) == 0:
        angles = np.arange(directions) * (2.0 * math.pi / directions)
        world = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    else:
        world = np.asarray(directions, dtype=float).reshape(-1, 2)
    c, s = math.cos(state[2]), math.sin(state[2])
    body = np.stack([c * world[:, 0] + s * world[:, 1], -s * world[:, 0] + c * world[:, 1],
                     np.zeros(world.shape[0])], axis=1)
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

    def plan_key(self, state, U, rows, settings):
        """(time to capture [s], room [m]) of plan U (N, 3) from state, then standing still,
        among every obstacle (``rows`` as in ``plan``); (lookahead, +inf) without obstacles."""
        steps = self.lookahead_steps(settings)
        rows = np.asarray(rows, dtype=float)
        if rows.size == 0:
            return steps * settings.Ts, math.inf
        t, room = capture(positions_of_plan(state, U, settings.Ts, steps),
                          obstacle_paths(rows, settings.Ts, steps),
                          safety_radii(rows, settings, steps), settings.Ts)
        return float(t), float(room)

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
        # Quick test: no mover can come within reach of anywhere the robot can be.
        reach = max(s.input_bounds[0], s.input_bounds[1]) * math.sqrt(2.0) * lookahead
        distance = np.hypot(rows[:, 0] - state[0], rows[:, 1] - state[1])
        speed = np.hypot(rows[:, 2], rows[:, 3])
        near = mask & (distance - radii[-1] - speed * lookahead - reach < 0.0)
        if not near.any():
            self._direction = None
            return Escape(False, lookahead)
        centres = obstacle_paths(rows, s.Ts, steps)
        plan_path = positions_of_plan(state, U_plan, s.Ts, steps)
        plan_t, _ = capture(plan_path, centres, radii, s.Ts, mask)
        if float(plan_t) >= lookahead:
            self._direction = None
            return Escape(False, float(plan_t))
        plan_t, plan_room = (float(v) for v in capture(plan_path, centres, radii, s.Ts))
        # The barrier's own way out: straight away from the nearest closing mover (where the
        # linearised barrier points), inside the arena. Free for the lookahead -> the MPC's own
        # yield suffices: not cornered, no escape.
        gaps = np.where(near, distance - radii[0], np.inf)
        nearest = int(np.argmin(gaps))
        away = state[:2] - rows[nearest, :2]
        if float(np.hypot(away[0], away[1])) > 1e-9:
            away = away / float(np.hypot(away[0], away[1]))
            _, away_paths = fan_paths(state, s, steps, away[None, :])
            away_t, _ = capture(away_paths[0], centres, radii, s.Ts)
            if float(away_t[0]) >= lookahead:
                self._direction = None
                return Escape(False, plan_t)
        world, paths = fan_paths(state, s, steps)
        t, room = capture(paths, centres, radii, s.Ts)          # (2, D): every obstacle counts
        excursion = arena_excursion(paths[1], s.arena)
        # The arena rule (module docstring): inside unless every inside escape touches an
        # obstacle and leaving is better.
        inside = _best(t[0], room[0], np.zeros_like(excursion))
        leaving = _best(t[1], room[1], excursion)
        touching = None
        if t[0][inside] < lookahead:
            contact = np.full_like(radii, 1.0) * (s.robot_radius + rows[:, 4])
            touch_t, _ = capture(paths[0], centres, contact, s.Ts)
            touching = bool(np.all(touch_t < lookahead))
        if touching and _better((t[1][leaving], room[1][leaving]),
                                (t[0][inside], room[0][inside])):
            variant, index = 1, leaving
        else:
            variant, index = 0, inside
        # Hysteresis: keep last step's direction while it is nearly as good.
        if self._direction is not None:
            previous = int(np.argmax(world @ self._direction))
            if not _better((t[variant][index], room[variant][index]),
                           (t[variant][previous], room[variant][previous])):
                index = previous
        esc_t, esc_room = float(t[variant][index]), float(room[variant][index])
        if not _better((esc_t, esc_room), (plan_t, plan_room)):
            self._direction = None
            return Escape(True, plan_t, capture_s=esc_t, room_m=esc_room)
        self._direction = world[index]
        return Escape(True, plan_t, U=guess_along(state, paths[variant][index], s, s.N),
                      direction=world[index].copy(), capture_s=esc_t, room_m=esc_room,
                      leaves_arena=bool(variant == 1 and excursion[index] > 1e-9))


def better(a, b):
    """Motion a = (time to capture [s], room [m]) leaves more room than b: it is captured a whole
    CAPTURE_BUCKET_S later, or in the same bucket with ROOM_GAIN_M more room."""
    return _better(a, b)


def _better(a, b):
    bucket_a, bucket_b = _bucket(a[0]), _bucket(b[0])
    if bucket_a != bucket_b:
        return bucket_a > bucket_b
    return a[1] > b[1] + ROOM_GAIN_M


def _bucket(t):
    return int(math.floor(t / CAPTURE_BUCKET_S + 1e-9))


def mover_mask(rows, obstacles):
    """The obstacles (M,) that may trigger an escape: not static (``is_static``, default False)
    and moving at MOVING_SPEED_M_S or more with a trusted velocity (TRUSTED_VELOCITY_STD_M_S);
    ``rows`` (M, >=4) their (x, y, vx, vy, radius, enabled, velocity_std)."""
    rows = np.asarray(rows, dtype=float)
    if rows.size == 0:
        return np.zeros(0, dtype=bool)
    moving = np.array([not getattr(ob, 'is_static', False) for ob in obstacles], dtype=bool)
    return moving & _trusted_mover(rows)


def _mover_mask(rows, movers):
    rows = np.asarray(rows, dtype=float)
    if movers is not None:
        return np.asarray(movers, dtype=bool).reshape(-1)
    if rows.size == 0:
        return np.zeros(0, dtype=bool)
    return _trusted_mover(rows)


def _trusted_mover(rows):
    """Moving at MOVING_SPEED_M_S or more with a velocity estimate within
    TRUSTED_VELOCITY_STD_M_S (column 6, velocity_std, when the rows have it)."""
    moving = np.hypot(rows[:, 2], rows[:, 3]) >= MOVING_SPEED_M_S
    if rows.shape[1] > 6:
        moving &= rows[:, 6] <= TRUSTED_VELOCITY_STD_M_S
    return moving


def _best(t, room, excursion):
    """Index of the best option: latest capture bucket, then most room, then least arena
    excursion."""
    buckets = np.floor(np.asarray(t) / CAPTURE_BUCKET_S + 1e-9)
    return int(np.lexsort((excursion, -np.asarray(room), -buckets))[0])


__all__ = ['Escape', 'EscapePlanner', 'ESCAPE_DIRECTIONS', 'CAPTURE_TOLERANCE_M', 'CAPTURE_BUCKET_S',
           'ROOM_GAIN_M', 'better', 'MOVING_SPEED_M_S', 'capture', 'mover_mask', 'fan_paths', 'guess_along',
           'positions_of_plan', 'safety_radii', 'obstacle_paths', 'arena_excursion']
