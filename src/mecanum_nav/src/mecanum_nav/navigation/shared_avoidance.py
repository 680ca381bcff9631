"""Shared avoidance for fleets (issue 20, part 4): robots predict each other by their published
plans and each takes its share of the barrier (ROS-free, numpy only).

A robot's **plan** (``RobotPlan``) is the applied MPC prediction of one control step: its centre
positions at ``stamp + m period_s``, m = 0 .. N, with its hedgehog address and robot radius. The
mpc_dcbf node publishes it (``/fleet/plan_<address>``, mecanum_nav/RobotPlan); offline
``FleetSimulator`` hands the same data to the other robots' navigators.

For a moving obstacle whose id is a fleet member's address with a **fresh** plan (age ``now -
stamp`` <= ``plan_timeout_s``) and a plan of the robot's own from its last step,
``shared_rows`` replaces the tracker's constant-velocity obstacle by a row of the controller's
own kind (centre, constant velocity, radius, velocity_std: no rebuild of the QP) that expresses
the **reciprocal share** s of the barrier:

    the robot i keeps  || p_i(k) - q(k) || >= s (R_i + R_j + d_safe),
    q(k) = (1 - s) P_i(k) + s P_j(k),

P_i its own last plan (moved to its current estimate), P_j the other's plan, both at now + k Ts.
With p_i = P_i + delta_i this is || (P_i - P_j) + delta_i / s || >= R_i + R_j + d_safe: robot i
counts its own departure from its plan 1/s times, i.e. it assumes the other takes the remaining
1 - s of the avoidance (reciprocal velocity obstacles, for the barrier; s = 1: full
responsibility against the other's committed plan). Both robots linearise the barrier around the
same pair of plans (the SCP-QP), so with s_i + s_j >= 1 their two half-planes together keep the
pair apart. The controller's row cannot have a safety circle smaller than the robot's own
(radius >= 0), so the share is at least (R_i + d_safe) / (R_i + R_j + d_safe) (0.53 for two
0.235 m robots and d_safe 0.03 m).

The row's constant velocity is the least-squares fit of q(k) over the horizon with q(0) fixed
(``fit_constant_velocity``); its velocity_std is the fit's worst residual per second of lead time
(the growth then covers every planned point, up to the controller's max_velocity_inflation),
its radius also grows by s ``plan_age_growth_m_s`` x the plan's age (how far the other robot may
have departed from a plan that old).

**Tie-break** (symmetric encounters, all pass right): when two robots drive at each other
head-on by their plans (each robot's planned velocity within ``tie_break_angle_rad`` of the line
of sight to the other, both faster than ``TIE_BREAK_MIN_SPEED_M_S``: neither side is better for
either), the row's centre moves ``tie_break_offset_m`` (ramped to 0 at the angle) to the robot's
left, perpendicular to the line of sight: each robot then passes the other on its right. Both
compute it from the same pair of plans, so the choice agrees without communication. A crossing
at an angle is not symmetric (one robot's natural side is behind the other): no tie-break.

A robot whose plan stands (fitted speed below ``reciprocal_min_speed_m_s``: holding at its goal,
waiting, stuck) cannot be counted on to do its part: its row is its plan with s = 1 (full
responsibility against its committed position; measured, the share with standing robots left
four-robot crossings deadlocked at the arena's edge).

**Full responsibility** (the tracker's obstacle unchanged, today's constant-velocity prediction):
no fresh plan of that robot (stale: older than ``plan_timeout_s``, or none), not a fleet member
(any other obstacle), no plan of the robot's own yet, or shared avoidance switched off
(``enabled`` false, the ablation).
"""
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np

from mecanum_nav.obstacles import ObstacleState

TIE_BREAK_MIN_SPEED_M_S = 0.05
"""[m/s] a robot planning slower than this is not in an encounter to break a tie of."""


def plan_topic(address) -> str:
    """The global topic of the plan of the fleet robot with hedgehog ``address``
    (mecanum_nav/FleetPlan)."""
    return '/fleet/plan_%d' % int(address)


@dataclass(frozen=True)
class RobotPlan:
    """One robot's published plan: ``positions`` (n, 2) [m] of its centre in the map frame at
    ``stamp + m period_s`` [s], m = 0 .. n-1 (n >= 2); ``address`` its hedgehog address (the id
    the others' trackers give it); ``radius`` [m] its robot radius."""
    address: int
    stamp: float
    period_s: float
    radius: float
    positions: np.ndarray

    def __post_init__(self):
        positions = np.asarray(self.positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 2 or positions.shape[0] < 2:
            raise ValueError('RobotPlan.positions: expected (n >= 2, 2) positions [m], got shape '
                             '%s' % (positions.shape,))
        if not np.all(np.isfinite(positions)):
            raise ValueError('RobotPlan.positions: every position must be finite')
        for name, low in (('stamp', None), ('period_s', 0.0), ('radius', 0.0)):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or \
                    not math.isfinite(value) or (low is not None and value <= low):
                raise ValueError('RobotPlan.%s: expected a finite number%s, got %r' % (
                    name, ' > %g' % low if low is not None else '', value))
        object.__setattr__(self, 'positions', positions)

    def age(self, now) -> float:
        """[s] how old the plan is at ``now`` (negative: stamped in the future)."""
        return float(now) - self.stamp

    def positions_at(self, times) -> np.ndarray:
        """The planned centre (len(times), 2) [m] at ``times`` [s]: linear between the planned
        points, before the first one the first, after the last one extrapolated along the last
        segment (the robot's last planned velocity)."""
        u = (np.asarray(times, dtype=float) - self.stamp) / self.period_s
        n = self.positions.shape[0]
        index = np.clip(np.floor(u), 0, n - 2).astype(int)
        frac = np.maximum(u - index, 0.0)
        start, step = self.positions[index], self.positions[index + 1] - self.positions[index]
        return start + frac[:, None] * step


@dataclass
class SharedAvoidanceSettings:
    """Shared avoidance of a fleet robot (module docstring); the mpc_dcbf parameters of the same
    names (``shared_avoidance`` for ``enabled``)."""
    enabled: bool = True
    """false: the ablation, every other robot predicted at constant velocity, full
    responsibility."""
    plan_timeout_s: float = 0.3
    """[s] a plan older than this is stale (3 control periods at 10 Hz)."""
    share: float = 0.5
    """[-] the robot's share s of a robot-robot barrier, in (0, 1] (raised to the smallest the
    controller can express, module docstring)."""
    plan_age_growth_m_s: float = 0.2
    """[m/s] how fast a robot may depart from its last published plan: the row's radius grows
    by s x this x the plan's age."""
    tie_break_offset_m: float = 0.05
    """[m] lateral shift of a head-on robot's row to the left (0: no tie-break)."""
    tie_break_angle_rad: float = 0.35
    """[rad] encounters closer to head-on than this get the tie-break (ramped from 0 here to
    the full offset head-on)."""
    reciprocal_min_speed_m_s: float = 0.0
    """[m/s] the share applies only to a robot whose plan moves at least this fast (its fitted
    speed); a robot planning to stand (holding, waiting, stuck) is avoided against its plan with
    full responsibility (0: always the share)."""

    def __post_init__(self):
        checks = (('plan_timeout_s', 0.0, 10.0, True), ('share', 0.0, 1.0, True),
                  ('plan_age_growth_m_s', 0.0, 5.0, False),
                  ('tie_break_offset_m', 0.0, 1.0, False),
                  ('tie_break_angle_rad', 0.0, math.pi / 2, True),
                  ('reciprocal_min_speed_m_s', 0.0, 5.0, False))
        for name, low, high, low_open in checks:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value > high or value < low or \
                    (low_open and value == low):
                raise ValueError('shared avoidance %s: expected a number in %s%g, %g], got %r'
                                 % (name, '(' if low_open else '[', low, high, value))


def fit_constant_velocity(lead_times, points, anchor):
    """Least-squares constant velocity through ``anchor`` (2,) [m] of ``points`` (n, 2) [m] at
    ``lead_times`` (n,) [s] > 0 after the anchor: v = sum t_k (q_k - q_0) / sum t_k^2, and the
    fit's worst residual per second of lead time, max_k ||q_k - (q_0 + v t_k)|| / t_k [m/s]
    (0 for no points). Returns (v (2,), residual speed)."""
    t = np.asarray(lead_times, dtype=float)
    d = np.asarray(points, dtype=float).reshape(-1, 2) - np.asarray(anchor, dtype=float)
    if t.size == 0:
        return np.zeros(2), 0.0
    if np.any(t <= 0.0):
        raise ValueError('fit_constant_velocity: lead times must be > 0 s')
    v = (t[:, None] * d).sum(axis=0) / float(np.dot(t, t))
    residual = np.hypot(*(d - t[:, None] * v).T) / t
    return v, float(residual.max())


def effective_share(share, own_radius, other_radius, d_safe):
    """The share the controller's row can express: max(share, (R_i + d_safe) / (R_i + R_j +
    d_safe)) (module docstring)."""
    reach = own_radius + other_radius + d_safe
    return max(float(share), (own_radius + d_safe) / reach)


def tie_break_offset(relative_position, own_velocity, other_velocity, settings):
    """[m] the tie-break's lateral shift (module docstring) of another robot at
    ``relative_position`` (other - robot) [m] for the planned velocities ``own_velocity`` and
    ``other_velocity`` [m/s]: tie_break_offset_m x (cos a - cos a_max) / (1 - cos a_max), a the
    larger of the angles between the robot's velocity and the line of sight to the other and
    between the other's velocity and the line of sight back, when a < a_max and both move;
    else 0."""
    d = np.asarray(relative_position, dtype=float)
    own = np.asarray(own_velocity, dtype=float)
    other = np.asarray(other_velocity, dtype=float)
    distance, own_speed, other_speed = math.hypot(*d), math.hypot(*own), math.hypot(*other)
    if settings.tie_break_offset_m == 0.0 or distance < 1e-9 or \
            min(own_speed, other_speed) < TIE_BREAK_MIN_SPEED_M_S:
        return 0.0
    closing = min(float(np.dot(d, own)) / (distance * own_speed),       # cos, 1 = head-on
                  -float(np.dot(d, other)) / (distance * other_speed))
    limit = math.cos(settings.tie_break_angle_rad)
    if closing <= limit:
        return 0.0
    return settings.tie_break_offset_m * (closing - limit) / (1.0 - limit)


def shared_row(obstacle, own_plan, other_plan, state_xy, now, N, Ts, own_radius, d_safe,
               inflation_m, settings):
    """The controller row (an ObstacleState) for the fleet robot ``obstacle`` with a fresh
    ``other_plan``, given the robot's own last plan ``own_plan``, its position estimate
    ``state_xy`` at ``now`` [s], horizon N, Ts [s], robot radius and d_safe [m] and the inflation
    of its own position uncertainty ``inflation_m`` [m] (module docstring)."""
    times = now + Ts * np.arange(N + 1)
    own = own_plan.positions_at(times)
    own += np.asarray(state_xy, dtype=float)[:2] - own[0]
    other = other_plan.positions_at(times)
    lead = Ts * np.arange(1, N + 1)
    v_own, _ = fit_constant_velocity(lead, own[1:], own[0])
    v_other, _ = fit_constant_velocity(lead, other[1:], other[0])
    s = effective_share(settings.share, own_radius, other_plan.radius, d_safe)
    if math.hypot(*v_other) < settings.reciprocal_min_speed_m_s:
        s = 1.0
    q = (1.0 - s) * own + s * other
    v, residual = fit_constant_velocity(lead, q[1:], q[0])
    centre = q[0].copy()
    relative = other[0] - own[0]
    offset = tie_break_offset(relative, v_own, v_other, settings)
    if offset > 0.0:
        centre += offset * np.array([-relative[1], relative[0]]) / math.hypot(*relative)
    age = max(other_plan.age(now), 0.0)
    radius = s * (own_radius + other_plan.radius + d_safe) - own_radius - d_safe
    radius = max(radius, 0.0) + s * settings.plan_age_growth_m_s * age + inflation_m
    return ObstacleState(x=float(centre[0]), y=float(centre[1]), vx=float(v[0]), vy=float(v[1]),
                         radius=float(radius), id=obstacle.id, is_static=False,
                         velocity_std=float(residual), age=obstacle.age)


def is_fresh(plan: Optional[RobotPlan], now, settings) -> bool:
    """A plan no older than plan_timeout_s and not stamped more than that in the future."""
    return plan is not None and abs(plan.age(now)) <= settings.plan_timeout_s


def shared_rows(obstacles: Sequence[ObstacleState], plans: Dict[int, RobotPlan],
                own_plan: Optional[RobotPlan], state_xy, now, N, Ts, own_radius, d_safe,
                inflation_m, settings) -> List[ObstacleState]:
    """``obstacles`` (the controller's slots) with each fleet robot that has a fresh plan
    replaced by its ``shared_row``; every other obstacle unchanged (full responsibility).
    ``plans``: the other robots' latest plans by address."""
    if not settings.enabled or own_plan is None or not plans:
        return list(obstacles)
    out = []
    for obstacle in obstacles:
        plan = None if obstacle.is_static else plans.get(int(obstacle.id))
        if is_fresh(plan, now, settings):
            obstacle = shared_row(obstacle, own_plan, plan, state_xy, now, N, Ts, own_radius,
                                  d_safe, inflation_m, settings)
        out.append(obstacle)
    return out


__all__ = ['RobotPlan', 'SharedAvoidanceSettings', 'TIE_BREAK_MIN_SPEED_M_S', 'effective_share',
           'fit_constant_velocity', 'is_fresh', 'plan_topic', 'shared_row', 'shared_rows', 'tie_break_offset']
