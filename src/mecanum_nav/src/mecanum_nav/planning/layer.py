"""The path layer as one stateful object: ``PathLayer.update(t, robot_pose, static_obstacles, goal)``
returns the reference the MPC should track (or None when there is nothing to track) and keeps
``status`` (state, reason, replans) for the node's status and diagnostics.

It plans once per goal with the visibility-graph planner and then only replans when

- the goal moves (position or heading) beyond its tolerance            -> reason 'goal',
- the static obstacles change beyond their tolerance (added, removed,
  moved or resized)                                                     -> reason 'obstacles',
- the robot is farther from the path than ``off_path_distance_m``       -> reason 'off_path',
- no progress toward the goal for ``stall_time_s`` while not at it      -> reason 'stall'
  (from where the robot is; moving obstacles slower than
  ``parked_obstacle_speed_m_s`` are then planned around as if static),
- the navigator asks (``replan``: the path ahead is hidden from the robot) -> reason 'sight'.

Progress is the remaining path length to the goal: it must fall by ``progress_min_m``. Without
progress for ``stall_timeout_s`` (the stall replan included) the state becomes 'stalled' with a
reason; the reference is still returned (the robot keeps trying safely; the caller decides
whether to give the goal up) and progress clears the state again. No ROS, no CasADi.
"""
import logging
import math
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from mecanum_common.conversions import angle_difference
from mecanum_nav.homotopy import COMMIT_ANGLE_RAD, SIDE_REACH_M, same_topology
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.planning.visibility import STATUS_AT_GOAL, PathPlanner, PlanResult
from mecanum_nav.reference import ProgressPathReference, SetpointReference

LOG = logging.getLogger('rosout')

STATE_IDLE = 'idle'
STATE_FOLLOWING = 'following'
STATE_REACHED = 'reached'
STATE_STALLED = 'stalled'
STATE_NO_PATH = 'no_path'


@dataclass
class PathLayerStatus:
    """What the path layer is doing (for ~status, diagnostics and tests)."""
    state: str = STATE_IDLE
    """'idle' (no goal), 'following', 'reached', 'stalled' or 'no_path' (the goal is refused)."""
    reason: str = ''
    """Human-readable why of the state ('no collision-free path ...', 'no progress ...')."""
    replans: int = 0
    """Plans made since construction (the first plan of a goal included)."""
    last_replan_reason: str = ''
    """'goal', 'obstacles', 'off_path' or 'stall' (the first plan of a goal is 'goal')."""
    last_replan_time: float = -math.inf
    plan: Optional[PlanResult] = None
    """The planner's last result (path, escape / approach points, status, message)."""
    remaining_m: float = math.nan
    """Path length still to go from the robot's projection [m]."""
    distance_from_path_m: float = math.nan
    replan_log: List[tuple] = field(default_factory=list)
    """(t, reason) of every plan."""
    sides: tuple = ()
    """The current plan's topology: ``path_sides`` of the obstacles it was planned around."""
    topology_switches: int = 0
    """Replans of the current goal whose path goes round an obstacle on the other side than the
    rest of the previous path (from its anchor) did; an obstacle beside or behind the robot that
    the new path only leaves has no side (``path_sides``)."""


class PathLayer:
    """Global path layer for one robot (see the module docstring).

    arena (x_min, x_max, y_min, y_max), robot_radius, d_safe [m] and v_max [m/s] are the
    controller's (``for_controller`` takes them from ControllerSettings).
    """

    def __init__(self, settings: PathLayerSettings, arena, robot_radius, d_safe, v_max):
        if not (math.isfinite(v_max) and v_max > 0.0):
            raise ValueError('v_max must be a finite number > 0 m/s, got %r' % (v_max,))
        self.settings = settings
        self.planner = PathPlanner(arena, robot_radius, d_safe, settings.clearance_margin_m)
        self.speed = settings.speed_fraction * float(v_max)
        self.status = PathLayerStatus()
        self.reference = None
        self._goal = None
        self._planned_obstacles = []
        self._parked = []
        self._best_remaining = math.inf
        self._last_progress_time = 0.0
        self._stall_replanned = False
        self._last_result = None
        self._flipped = False   # the last plan passes an obstacle ahead on the other side
        self._around = []       # the obstacles (static snapshots) the reference was planned round

    @property
    def parked(self):
        """The movers the last stall replan planned around as static (snapshots with x, y,
        radius, id)."""
        return list(self._parked)

    @classmethod
    def for_controller(cls, settings: PathLayerSettings, controller_settings):
        c = controller_settings
        return cls(settings, c.arena, c.robot_radius, c.d_safe, c.v_max)

    # ------------------------------------------------------------------------------- triggers

    def _goal_changed(self, goal):
        if self._goal is None:
            return True
        s = self.settings
        return (math.hypot(goal[0] - self._goal[0], goal[1] - self._goal[1]) > s.goal_tolerance_m
                or abs(angle_difference(goal[2], self._goal[2])) > s.goal_heading_tolerance_rad)

    def _obstacles_changed(self, obstacles):
        """True unless every obstacle has a planned one within tolerance (centre and radius) and
        the counts agree."""
        planned = self._planned_obstacles
        if len(planned) != len(obstacles):
            return True
        tolerance = self.settings.obstacle_tolerance_m
        unmatched = list(range(len(planned)))
        for obstacle in obstacles:
            match = next((i for i in unmatched
                          if math.hypot(obstacle.x - planned[i][0], obstacle.y - planned[i][1]) <= tolerance
                          and abs(obstacle.radius - planned[i][2]) <= tolerance), None)
            if match is None:
                return True
            unmatched.remove(match)
        return False

    # ------------------------------------------------------------------------------- planning

    def _plan(self, t, pose, obstacles, goal, reason, parked=(), transient=()):
        """Plan for (goal, obstacles + parked + transient) and, if that succeeds, build the new
        reference (``transient``: slow movers where they are now, for this route choice only,
        not kept as parked). The goal and obstacles are recorded either way (so a refused goal
        is not retried every tick, only when it or the obstacles change). Returns the
        PlanResult."""
        result = self.planner.plan(pose[:2], goal[:2],
                                   list(obstacles) + list(parked) + list(transient))
        if transient and not result.ok:   # a mover where the robot must pass: plan without it
            result = self.planner.plan(pose[:2], goal[:2], list(obstacles) + list(parked))
        self._last_result = result
        status = self.status
        status.replans += 1
        status.last_replan_reason, status.last_replan_time = reason, float(t)
        status.replan_log.append((float(t), reason))
        self._goal = np.array(goal, dtype=float)
        self._planned_obstacles = [(o.x, o.y, o.radius) for o in obstacles]
        if not result.ok:
            return result
        status.plan = result
        # a path passes an obstacle (has a side of it) within SIDE_REACH_M of its inflated circle
        planner = self.planner
        reach = planner.robot_radius + planner.d_safe + planner.clearance_margin + SIDE_REACH_M
        around = list(obstacles) + list(parked)
        sides = path_sides(result.path, around, reach) if result.path is not None else ()
        # Compared with the rest of the path followed so far (from its anchor), round the
        # obstacles as they were when it was planned: one the robot is beside or has passed
        # and only leaves is no side of either.
        previous = self.reference
        ahead = path_sides(previous.path, self._around, reach, s_from=previous.s_anchor) \
            if isinstance(previous, ProgressPathReference) else status.sides
        self._around = [_as_static(o) for o in around]
        self._flipped = reason != 'goal' and not same_topology(ahead, sides)
        if self._flipped:
            status.topology_switches += 1
            LOG.info('path layer: the new path (%s) passes an obstacle on the other side', reason)
        status.sides = sides
        self._parked = list(parked)
        s = self.settings
        if result.status == STATUS_AT_GOAL:
            self.reference = SetpointReference(goal)
        else:
            self.reference = ProgressPathReference(result.path, self.speed, goal[2], heading=s.heading,
                                                   t_start=t, window_back_m=s.window_back_m,
                                                   window_ahead_m=s.window_ahead_m,
                                                   tangent_blend_m=s.tangent_blend_m)
            self.reference.advance(t, pose)
        self._best_remaining = self._remaining()
        LOG.info('path layer: planned (%s): %s, %.2f m', reason, result.message,
                 result.path.length if result.path is not None else 0.0)
        return result

    def _remaining(self):
        reference = self.reference
        if isinstance(reference, ProgressPathReference):
            return reference.length - reference.s_anchor
        return 0.0

    def _refuse(self, result):
        self.reference = None
        self.status.plan = result
        self.status.state = STATE_NO_PATH
        self.status.reason = result.message
        LOG.warning('path layer: goal refused: %s', result.message)
        return None

    def reset(self):
        """Forget the goal and the plan (e.g. goal cancelled); the replan count is kept."""
        replans = self.status.replans
        self.status = PathLayerStatus(replans=replans)
        self.reference, self._goal, self._planned_obstacles, self._parked = None, None, [], []
        self._around = []
        self._best_remaining, self._stall_replanned = math.inf, False

    def update(self, t, robot_pose, static_obstacles, goal, moving_obstacles=()):
        """One tick at time t [s]: robot_pose (x, y, theta), static obstacles (objects with x, y,
        radius [m]), goal (x, y, theta) or None, optional moving obstacles (objects with x, y, vx,
        vy, radius) for the stall replan. Returns the Reference to track, or None (no goal, or the
        goal is refused: ``status.state`` 'no_path', ``status.reason`` says why)."""
        s = self.settings
        t = float(t)
        pose = np.asarray(robot_pose, dtype=float).reshape(3)
        if goal is None:
            self.reset()
            return None
        goal = np.asarray(goal, dtype=float).reshape(3)
        static_obstacles = list(static_obstacles)
        if self._goal_changed(goal):
            self._last_progress_time, self._stall_replanned = t, False
            self.status.sides, self.status.topology_switches = (), 0
            self.reference = None
            if not self._plan(t, pose, static_obstacles, goal, 'goal').ok:
                return self._refuse(self._last_result)
        elif self._obstacles_changed(static_obstacles):
            if not self._replan_keeping_sides(t, pose, static_obstacles, goal):
                return self._refuse(self._last_result)
        elif self.reference is None:
            return None  # refused before, and neither the goal nor the obstacles changed
        if self._parked:
            self._forget_parked(t, pose, static_obstacles, goal, moving_obstacles)
        reference = self.reference
        if isinstance(reference, SetpointReference):
            self.status.state, self.status.reason = STATE_REACHED, ''
            return reference
        _, off = reference.advance(t, pose)
        if math.hypot(pose[0] - goal[0], pose[1] - goal[1]) <= s.reached_tolerance_m:
            self.status.remaining_m = reference.length - reference.s_anchor
            self.status.distance_from_path_m = off
            self.status.state, self.status.reason = STATE_REACHED, ''
            self._last_progress_time, self._stall_replanned = t, False
            return reference
        if off > s.off_path_distance_m:
            if not self._plan(t, pose, static_obstacles, goal, 'off_path', self._parked,
                              self._slow_movers(moving_obstacles)).ok:
                return self._refuse(self._last_result)
            reference = self.reference
            if isinstance(reference, SetpointReference):
                return reference
            _, off = reference.advance(t, pose)
        remaining = reference.length - reference.s_anchor
        self.status.remaining_m, self.status.distance_from_path_m = remaining, off
        if remaining < self._best_remaining - s.progress_min_m:
            self._best_remaining = remaining
            self._last_progress_time, self._stall_replanned = t, False
            if self.status.state == STATE_STALLED:
                LOG.info('path layer: progress again')
        if self.status.state != STATE_STALLED or t - self._last_progress_time < s.stall_timeout_s:
            self.status.state, self.status.reason = STATE_FOLLOWING, ''
        waited = t - self._last_progress_time
        if waited >= s.stall_time_s and not self._stall_replanned:
            self._stall_replan(t, pose, static_obstacles, goal, moving_obstacles)
        if waited >= s.stall_timeout_s:
            if self.status.state != STATE_STALLED:
                LOG.warning('path layer: stalled %.2f m from the goal', remaining)
            self.status.state = STATE_STALLED
            self.status.reason = ('no progress toward the goal for %.1f s (%.2f m of path left; '
                                  'replanned at t = %.1f s)'
                                  % (waited, remaining, self.status.last_replan_time))
        return self.reference

    def _slow_movers(self, moving_obstacles):
        """The movers slower than ``parked_obstacle_speed_m_s``, as static snapshots: a replan
        from where the robot is (off the path, or out of its sight) chooses the route round them
        as they stand now (a slow walker beside a post closes that side for a while)."""
        return [_as_static(o) for o in moving_obstacles
                if math.hypot(getattr(o, 'vx', 0.0), getattr(o, 'vy', 0.0))
                < self.settings.parked_obstacle_speed_m_s]

    def replan(self, t, robot_pose, static_obstacles, reason, min_interval_s=1.0,
               moving_obstacles=()):
        """Plan again from where the robot is, for the current goal (around the same parked
        movers), at most once per ``min_interval_s`` [s]: the navigator asks when the path
        ahead is hidden from the robot (it was pushed to the other side of a static obstacle
        than its path takes). True when a new reference was planned; on failure the current
        one is kept."""
        t = float(t)
        if self._goal is None or self.reference is None or \
                t - self.status.last_replan_time < min_interval_s:
            return False
        # (a failed plan leaves the reference, the parked movers and status.plan as they were)
        return self._plan(t, np.asarray(robot_pose, dtype=float).reshape(3),
                          list(static_obstacles), self._goal, reason, self._parked,
                          self._slow_movers(moving_obstacles)).ok

    def _replan_keeping_sides(self, t, pose, static_obstacles, goal):
        """The static obstacles changed: plan again, but keep the current path when the new one
        passes an obstacle on the other side than the current path's rest (a topology switch,
        see ``_plan``) while the current path is still clear of the changed obstacles and the
        new one is not shorter than the current path's rest by more than
        ``topology_hysteresis`` (a fraction). False when no path is left (refused)."""
        previous, previous_plan = self.reference, self.status.plan
        previous_sides, switches = self.status.sides, self.status.topology_switches
        previous_around = self._around
        result = self._plan(t, pose, static_obstacles, goal, 'obstacles', self._parked)
        if not result.ok:
            return False
        keep = (isinstance(previous, ProgressPathReference) and result.path is not None
                and self._flipped
                and result.path.length > (1.0 - self.settings.topology_hysteresis)
                * (previous.length - previous.s_anchor)
                and self._clear(previous, list(static_obstacles) + self._parked))
        if keep:
            LOG.info('path layer: kept the current path (its sides); the replan is not shorter '
                     'by %.0f %%', 100.0 * self.settings.topology_hysteresis)
            self.reference, self.status.plan = previous, previous_plan
            self.status.sides, self.status.topology_switches = previous_sides, switches
            self._around = previous_around
            self._best_remaining = self._remaining()
        return True

    def _clear(self, reference, obstacles):
        """The rest of ``reference``'s path (from its anchor) keeps robot_radius + d_safe from
        every obstacle (sampled every 2 cm)."""
        planner = self.planner
        rest = reference.length - reference.s_anchor
        s = reference.s_anchor + np.linspace(0.0, rest, max(int(math.ceil(rest / 0.02)), 1) + 1)
        points = reference.path.points_at(s)
        for o in obstacles:
            needed = float(o.radius) + planner.robot_radius + planner.d_safe
            if np.min(np.hypot(points[:, 0] - o.x, points[:, 1] - o.y)) < needed:
                return False
        return True

    def _forget_parked(self, t, pose, static_obstacles, goal, moving_obstacles):
        """Parked movers (planned around as static at a stall replan) are forgotten once they
        move again (faster than ``parked_obstacle_speed_m_s``), leave their parking place (by
        more than ``obstacle_tolerance_m``) or are no longer reported; the path is then planned
        again without them (reason 'parked'), so no detour is driven round a ghost."""
        s = self.settings
        movers = {int(getattr(o, 'id', -1)): o for o in moving_obstacles}
        kept = []
        for snapshot in self._parked:
            mover = movers.get(snapshot.id)
            if mover is not None and math.hypot(mover.vx, mover.vy) < s.parked_obstacle_speed_m_s \
                    and math.hypot(mover.x - snapshot.x, mover.y - snapshot.y) <= \
                    s.obstacle_tolerance_m:
                kept.append(snapshot)
        if len(kept) == len(self._parked):
            return
        LOG.info('path layer: %d parked mover(s) moved on: planning without them',
                 len(self._parked) - len(kept))
        self._parked = kept
        self._plan(t, pose, static_obstacles, goal, 'parked', kept)   # failed: the path stays

    def _stall_replan(self, t, pose, static_obstacles, goal, moving_obstacles):
        """Plan again from where the robot is, around parked movers too; on failure keep the
        current reference (the robot goes on trying; the stall timeout reports it)."""
        self._stall_replanned = True
        parked = self._slow_movers(moving_obstacles)
        # (a failed plan leaves the reference and the parked movers as they were)
        if not self._plan(t, pose, static_obstacles, goal, 'stall', parked).ok and parked:
            self._plan(t, pose, static_obstacles, goal, 'stall')


def path_sides(path, obstacles, reach_m, s_from=0.0, spacing_m=0.02):
    """The topology of ``path`` from arc length ``s_from`` [m] on among ``obstacles`` (objects
    with x, y, radius and id): for each obstacle whose edge that part comes within ``reach_m`` of
    (at its points every ``spacing_m``) and goes round (the bearing from the obstacle to those
    points turns by at least ``homotopy.COMMIT_ANGLE_RAD``: an obstacle beside or behind where
    the part starts, which it only leaves, or one it ends in front of, is passed by no part of
    it), on which side the path passes it, as ((id, +1: the obstacle on the path's right / -1:
    on its left), ...) sorted by id."""
    obstacles = list(obstacles)
    s_from = min(max(float(s_from), 0.0), path.length)
    rest = path.length - s_from
    if rest <= 1e-9 or not obstacles:
        return ()
    points = path.points_at(s_from + np.linspace(0.0, rest,
                                                 max(int(math.ceil(rest / spacing_m)), 1) + 1))
    centres = np.array([(float(o.x), float(o.y)) for o in obstacles])
    radii = np.array([float(o.radius) for o in obstacles])
    dx = points[:, 0:1] - centres[None, :, 0]          # (K, obstacles)
    dy = points[:, 1:2] - centres[None, :, 1]
    near = np.min(np.hypot(dx, dy), axis=0) - radii <= reach_m
    if not near.any():
        return ()
    # swept_angle for every near obstacle at once (a static obstacle: bearings of the points)
    turns = np.diff(np.arctan2(dy[:, near], dx[:, near]), axis=0)
    turned = np.sum((turns + math.pi) % (2.0 * math.pi) - math.pi, axis=0)
    out = []
    for obstacle, angle in zip((o for o, n in zip(obstacles, near) if n), turned):
        if abs(angle) >= COMMIT_ANGLE_RAD:
            # clockwise round it: the path passes on its left, the obstacle on the path's right
            out.append((int(getattr(obstacle, 'id', -1)), 1 if angle < 0.0 else -1))
    return tuple(sorted(out))


@dataclass
class _StaticSnapshot:
    x: float
    y: float
    radius: float
    id: int = -1


def _as_static(obstacle):
    return _StaticSnapshot(float(obstacle.x), float(obstacle.y), float(obstacle.radius),
                           int(getattr(obstacle, 'id', -1)))
