"""The navigator: one supervisor owning every decision of a navigating robot, ROS-free.

The mpc_dcbf node, the offline simulator and campaigns all call it the same way, once per control
period::

    command = navigator.step(now, pose_estimate, obstacle_report)

and feed it goals (``submit_goal``), paths (``submit_path``), a scenario's reference
(``load_scenario``), the operator stop and the mission start. It decides:

* goal and path intake with validation and refusal (frame, finite, arena, safety circles, the path
  layer finding no collision-free path);
* the mode machine (``modes.Mode``) with a typed ``modes.Reason`` for every step that is not plain
  tracking: zero command without the barrier only while the pose is unknown or stale or the
  operator stopped; otherwise the barrier acts: the controller tracks, or holds a set-point (no
  /obstacles yet: with the scenario's static obstacles; a stale array: with grown discs,
  ``grown_discs``); a step that raised holds through the controller's fallback search
  (``_failed_hold``); while the heading is uncertain a translation is commanded only if it is
  safe for every heading in the uncertainty cone (``cone_limited``);
* the path layer (``planning.PathLayer``) for goals, the homotopy candidates of clicked goals,
  heading acquisition while the heading is uncertain;
* the stall watch: the path layer's, a progress watch for goals without it, and after arrival
  (pushed off the goal: drive back; the goal taken by an obstacle: ``Reason.GOAL_TAKEN``);
* staleness of the pose and the obstacles, and the obstacle-set policy (``policy``): the planner
  and goal checks see every known obstacle, the controller's slots go to the most threatening;
* what the base executes (``applied``): every command, the controller's or not, moves it as
  base_node moves its wheels (``base_executes``: the real mecanum_base saturation and acceleration
  limit over one control period), and every controller step gets it as the previous input of its
  wheel-speed rate rows. A certified command (within the rate rows) is executed unchanged; a
  command without the controller (zero at the operator stop or with the pose unknown, the
  fallback search's, a heading-acquisition move, a cone-limited translation) is ramped by the
  base at its acceleration limit, and the controller continues from the ramp's state: the
  operator stop decelerates at the base's limit, it does not jump to zero.

Times are seconds of one clock (ROS time in the node, simulated time offline). It logs through
``logging.getLogger('rosout')``, so its messages reach /rosout under a node.
"""
import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from mecanum_base.kinematics import (MecanumGeometry, forward_kinematics, inverse_kinematics,
                                     limit_acceleration, saturate)
from mecanum_common.conversions import angle_difference
from mecanum_nav.heading_acquisition import AcquisitionSettings, HeadingAcquisition
from mecanum_nav.navigation import policy
from mecanum_nav.controller.mpc import fallback_search
from mecanum_nav.navigation.modes import SAFETY_LEVELS, Action, Level, Mode, Reason
from mecanum_nav.navigation.shared_avoidance import (RobotPlan, SharedAvoidanceSettings, is_fresh,
                                                     shared_rows)
from mecanum_nav.obstacle_tracker import inflation
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.planning.layer import STATE_STALLED, PathLayer
from mecanum_nav.reference import (PathReference, ProgressPathReference, SetpointReference,
                                   SightReference)

FRESH_AGE_S = 0.5
"""[s] a mover whose last fix is at most this old is reporting (its radius is the ungrown one)."""

SIGHT_AHEAD_MIN_M = 0.1
"""[m] less of the path ahead than this in line of sight: the path layer replans from the robot."""

LOG = logging.getLogger('rosout')
# [m] beyond twice the distance v_max covers between two steps: a jump of the estimate
ESTIMATE_JUMP_MARGIN_M = 0.15
# Translation scales tried by cone_limited, largest first (0: rotation only).
CONE_SCALES = (1.0, 0.5, 0.25, 0.125, 0.0)
# StepResult.safety of a command from the fallback search after a failed step, by its kind.
SEARCH_SAFETY = {'stop': 'fallback-stop', 'escape': 'fallback-stop', 'unsafe': 'unsafe'}
"""The safety label of a least-violation search's pick, as MpcController.step labels it."""


@dataclass
class PoseEstimate:
    """The robot's pose estimate as received (/robot/odometry, or the offline feed)."""
    received: float
    """Time of receipt [s] (staleness is measured from it)."""
    state: np.ndarray
    """(x [m], y [m], theta [rad]) in the map frame."""
    position_covariance: tuple = (0.0, 0.0, 0.0, 0.0)
    """(xx, xy, yx, yy) [m^2] of the position."""
    yaw_std: float = 0.0
    """Standard deviation of the heading [rad]; inf = unknown."""


@dataclass
class ObstacleReport:
    """One obstacle list as received (/obstacles, or the offline feed)."""
    stamp: float
    """Time the positions refer to [s]."""
    received: float
    """Time of receipt [s]."""
    obstacles: List[ObstacleState] = field(default_factory=list)
    """Every known obstacle; radius = the tracker's effective radius; age = of its last fix."""
    never_reported: List[int] = field(default_factory=list)
    """Configured obstacle hedgehog addresses that have never reported (no position)."""


@dataclass
class NavigationCommand:
    """The outcome of one ``Navigator.step``: what to command and everything to report."""
    twist: np.ndarray
    """(v_long [m/s], v_lat [m/s], omega [rad/s]) to command now."""
    mode: Mode
    reason: Reason
    text: str
    """The reason with its details ('' while tracking)."""
    level: Level
    """Diagnostics level of the step: the reason's and the safety mechanism's, the worse."""
    safety: str = 'none'
    result: object = None
    """The controller's StepResult (None when the controller did not run)."""
    x_ref: Optional[np.ndarray] = None
    state: Optional[np.ndarray] = None
    obstacles: List[ObstacleState] = field(default_factory=list)
    """Every known obstacle at this step (what the planner and the goal checks see)."""
    controller_obstacles: List[ObstacleState] = field(default_factory=list)
    """The ones the controller constrained (result.h columns, in order)."""
    distance_to_goal: float = math.nan
    replanned: Optional[tuple] = None
    """(reference, t_from [s]) when a new reference path was planned this step."""

    @property
    def controller_ran(self):
        return self.result is not None


class ProgressWatch:
    """No progress toward a goal: the remaining distance must fall by ``progress_min_m`` within
    ``timeout_s`` [s], else ``stalled`` (cleared again by progress)."""

    def __init__(self, progress_min_m, timeout_s):
        self.progress_min_m, self.timeout_s = float(progress_min_m), float(timeout_s)
        self.reset(0.0)

    def reset(self, now):
        self.best = math.inf
        self.since = float(now)

    def update(self, now, remaining_m):
        if remaining_m < self.best - self.progress_min_m:
            self.best, self.since = remaining_m, float(now)
        return now - self.since >= self.timeout_s

    def waited(self, now):
        return now - self.since


class Navigator:
    """The supervisor (module docstring). ``controller``: an ``MpcController`` built once;
    ``settings``: ``node_settings.MpcDcbfSettings`` (the node's parameters; offline from the same
    config/mpc_dcbf.yaml); ``goal_tolerance_m`` [m], ``goal_tolerance_rad`` [rad]: override
    settings.goal_tolerance_m / goal_tolerance_rad (a scenario's own). ``address``: the robot's
    hedgehog address in a fleet (default settings.robot_address; 0: not a fleet member, no
    plan); ``shared_avoidance``: a ``SharedAvoidanceSettings`` (default: from the settings'
    shared_avoidance, plan_timeout_s, robot_share, plan_age_growth_m_s, tie_break_offset_m,
    tie_break_angle_rad, reciprocal_min_speed_m_s).

    Fleets (``shared_avoidance``'s module docstring): ``receive_plan`` takes another robot's
    published plan; after each step ``plan`` is this robot's (None when the controller did not
    run or it has no address); the controller's slots of fleet robots with fresh plans become
    their shared rows (``shared_slots`` of the last step, ``counts['shared_rows']`` in all)."""

    def __init__(self, controller, settings, goal_tolerance_m=None, goal_tolerance_rad=None,
                 address=None, shared_avoidance=None):
        self.controller = controller
        self.options = settings
        self.address = int(settings.robot_address if address is None else address)
        self.shared = shared_avoidance if shared_avoidance is not None else \
            SharedAvoidanceSettings(
                enabled=settings.shared_avoidance, plan_timeout_s=settings.plan_timeout_s,
                share=settings.robot_share, plan_age_growth_m_s=settings.plan_age_growth_m_s,
                tie_break_offset_m=settings.tie_break_offset_m,
                tie_break_angle_rad=settings.tie_break_angle_rad,
                reciprocal_min_speed_m_s=settings.reciprocal_min_speed_m_s)
        self.fleet_plans = {}           # address -> the newest RobotPlan received of that robot
        self.plan = None                # this robot's plan of the last step (RobotPlan or None)
        self._own_plan = None           # the plan of the step before the current one
        self.shared_slots = 0           # controller slots taken by shared rows, last step
        self.frame_id = settings.frame_id
        self.goal_tolerance_m = goal_tolerance_m or settings.goal_tolerance_m
        self.goal_tolerance_rad = goal_tolerance_rad or settings.goal_tolerance_rad
        self.acquisition = HeadingAcquisition(AcquisitionSettings(
            speed_m_s=settings.heading_acquisition_speed_m_s,
            distance_m=settings.heading_acquisition_distance_m,
            attempts=settings.heading_acquisition_attempts))
        self.progress = ProgressWatch(settings.progress_min_m, settings.stall_timeout_s)
        self.counts = dict(steps=0, holds=0, fallbacks=0, failures=0, stale_stops=0,
                           rejected_goals=0, errors=0, acquisition_steps=0, replans=0,
                           pushed_off=0, cone_limited=0, overruns=0, base_limited=0,
                           shared_rows=0)
        self.applied = np.zeros(3)      # twist the base executes at the end of the last period
        self.goal_path_layer = None     # the path layer of clicked goals (None: bare goals)
        if settings.path_layer_settings.enabled:
            self.goal_path_layer = PathLayer.for_controller(settings.path_layer_settings,
                                                            controller.settings)
        self.path_layer = self.goal_path_layer
        self.path_goal = None           # goal pose the path layer plans to (None: no path layer)
        self.reference = None
        self.reference_label = ''
        self.mode = Mode.IDLE
        self.rejection = ''             # why the last goal was refused (mode STOPPED, holding)
        self.operator_stopped = False
        self.mission_start = None       # time the reference's t = 0 refers to
        self.waits_for_start = False
        self.hold_pose = None           # set-point while holding (None while tracking)
        self.stop_reason = None         # Reason of the current stop (None while the controller runs)
        self.paused_since = None        # time a trajectory stopped being tracked
        self.goal_reported = False
        self.covered_since = None       # time the goal's been inside an obstacle's safety circle
        self.pose = None                # the last PoseEstimate
        self.static_obstacles = []      # the configured static obstacles (held with before the
        #                                 first /obstacles): the scenario's (load_scenario)
        self.report = None              # the last ObstacleReport
        self._fresh_radius = {}         # mover id -> its radius while it reported (_left_the_room)
        self._new_reference = None      # (reference, t_from) to report with the next command
        self._throttle = {}
        self._last_now = 0.0
        self._last_state = None         # (time, state) of the last step's pose
        self._settings = None           # the controller's settings, cached (see settings)

    @property
    def topology_switches(self):
        """Side changes since the current goal or path was set: the applied candidate passing a
        mover on the other side than before (the controller's count) plus replanned paths
        passing a static obstacle on the other side (the path layer's)."""
        layer = self.path_layer
        planned = layer.status.topology_switches if layer is not None and \
            self.path_goal is not None else 0
        return int(getattr(self.controller, 'topology_switches', 0)) + planned

    @property
    def settings(self):
        """The controller's settings (Ts, N, limits, robot radius, d_safe), as of the last change
        made through the navigator (``MpcController.settings`` copies on every access: too dear
        several times a step)."""
        if self._settings is None:
            self._settings = self.controller.settings
        return self._settings

    def _update_controller(self, **changes):
        self._settings = None
        self.controller.update_settings(**changes)

    # -- intake ---------------------------------------------------------------------------------

    def load_scenario(self, scenario, wait_for_start=False):
        """Track a scenario's reference (its goal through its path layer when it has one); with
        ``wait_for_start`` the reference starts at ``start_mission``."""
        self.waits_for_start = bool(wait_for_start)
        self.static_obstacles = [o for o in scenario.obstacles_at(0.0) if o.is_static]
        self._set_reference(scenario.reference(), 'scenario %s' % scenario.name, None)
        if scenario.uses_planner:
            self.path_layer = PathLayer.for_controller(scenario.planner, self.settings)
            self.path_goal = np.asarray(scenario.reference().final_pose(), dtype=float)
        elif scenario.is_setpoint:
            self.path_layer, self.path_goal = None, None   # the scenario's bare goal

    def start_mission(self, now):
        if self.mission_start is None:
            self.mission_start = float(now)
            LOG.info('navigator: mission starts at t = %.2f s', now)

    def set_operator_stop(self, stopped):
        if bool(stopped) != self.operator_stopped:
            self.operator_stopped = bool(stopped)
            if stopped:
                LOG.warning('navigator: operator stop: zero command until it is released')
            else:
                LOG.info('navigator: operator stop released, resuming')

    def submit_goal(self, now, goal, frame_id=''):
        """A goal pose (x, y, theta). Returns '' when accepted, else why it was refused (the robot
        then holds its position)."""
        goal = np.asarray(goal, dtype=float).reshape(3)
        reason = self.goal_problem(now, frame_id, goal)
        if reason:
            self._refuse_goal(reason, goal)
            return reason
        LOG.info('navigator: new goal (%.2f, %.2f, %.2f rad)', *goal)
        self.acquisition.reset()   # a new goal gets new heading-acquisition attempts
        if self.settings.homotopy_candidates != self.options.goal_homotopy_candidates:
            # a clicked goal gets the candidates (no rebuild: not a structural setting)
            self._update_controller(homotopy_candidates=self.options.goal_homotopy_candidates)
        if self.path_layer is None:
            self.path_layer = self.goal_path_layer
        if self.path_layer is not None:
            self.path_layer.reset()
            self.path_goal = goal  # planned on the next control step, from the pose then
        self._set_reference(SetpointReference(goal), 'goal', now)
        return ''

    def submit_path(self, now, points, frame_id=''):
        """A path of (x, y) points followed at path_speed_m_s. Returns '' or why it was refused
        (then nothing changes)."""
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] != 2 or \
                not np.all(np.isfinite(points)):
            reason = 'needs >= 2 finite (x, y) points'
            LOG.error('navigator: rejected path: %s', reason)
            return reason
        for x, y in points:
            reason = self.goal_problem(now, frame_id, np.array([x, y, 0.0]),
                                       check_obstacles=False)
            if reason:
                LOG.error('navigator: rejected path: point (%.2f, %.2f): %s', x, y, reason)
                return 'point (%.2f, %.2f): %s' % (x, y, reason)
        heading = float(self.pose.state[2]) if self.pose is not None else 0.0
        reference = PathReference.waypoints(points, self.options.path_speed_m_s, heading=heading)
        self.path_goal = None
        self._set_reference(reference, 'path of %d points' % len(points), now)
        return ''

    def goal_problem(self, now, frame_id, goal, check_obstacles=True):
        """Why a goal cannot be accepted ('' when it can)."""
        if frame_id and frame_id.lstrip('/') != self.frame_id:
            return 'frame %r is not %r' % (frame_id, self.frame_id)
        if not np.all(np.isfinite(goal)):
            return 'not finite'
        x_min, x_max, y_min, y_max = self.settings.arena
        if not (x_min <= goal[0] <= x_max and y_min <= goal[1] <= y_max):
            return 'outside the arena x in [%.2f, %.2f], y in [%.2f, %.2f] m' % (
                x_min, x_max, y_min, y_max)
        if check_obstacles:
            hit = policy.covering(goal, self.known_obstacles(now, grown=False),
                                  self.settings.robot_radius,
                                  self.settings.d_safe)
            if hit is not None:
                obstacle, distance, needed = hit
                return 'inside the safety circle of obstacle %d (%.2f m from its centre, ' \
                       'needs %.2f m)' % (obstacle.id, distance, needed)
        return ''

    def apply_tuning(self, changes):
        """Apply validated controller setting changes; returns '' or the error (then nothing
        changes)."""
        try:
            self._update_controller(**changes)
        except (TypeError, ValueError) as error:
            LOG.error('navigator: rejected tuning %s: %s', changes, error)
            return str(error)
        LOG.info('navigator: tuning applied: %s', changes)
        return ''

    def _refuse_goal(self, reason, goal):
        self.counts['rejected_goals'] += 1
        self.reference = None
        self.path_goal = None
        self.mode = Mode.STOPPED
        self.rejection = 'goal rejected: %s' % reason
        LOG.error('navigator: rejected goal (%.2f, %.2f, %.2f rad): %s. Holding position.',
                  goal[0], goal[1], goal[2], reason)

    def _set_reference(self, reference, label, now):
        """``now`` None: the reference starts at the mission start (or the first step)."""
        self.reference = reference
        self.reference_label = label
        self.goal_reported = False
        self.rejection = ''
        self.hold_pose = None
        self.paused_since = None
        self.covered_since = None
        self.controller.reset()
        if now is not None or not self.waits_for_start:
            self.mission_start = None if now is None else float(now)
        self.progress.reset(0.0 if now is None else now)
        self.mode = Mode.SETPOINT if math.isinf(reference.duration()) else Mode.TRAJECTORY
        self._new_reference = (reference, 0.0)

    # -- what is known --------------------------------------------------------------------------

    def _in_arena(self, obstacle):
        """The obstacle's centre lies within the arena (the robot-centre bounds)."""
        x_min, x_max, y_min, y_max = self.settings.arena
        return x_min <= obstacle.x <= x_max and y_min <= obstacle.y <= y_max

    def _left_the_room(self, report):
        """The report with every mover that went silent outside the arena (the robot-centre
        bounds) as a still disc of the radius it had while it reported: it left the room the
        robot works in (e.g. out of the beacons' map, or through a door), and coming back it is
        seen again in the band of the map beyond the arena before it can reach the robot. Its
        disc stays (a person standing by the edge) but does not grow: a disc of a metre growing
        at walking speed round a hedgehog that walked out would push the robot into the
        furniture (the clutter family measured it) and take goals by the walls. Inside the
        arena a silent obstacle grows as the tracker reports it."""
        fresh, kept, changed = self._fresh_radius, [], False
        for b in report.obstacles:
            if not b.is_static:
                if b.age <= FRESH_AGE_S:
                    fresh[b.id] = b.radius
                elif b.id in fresh and not self._in_arena(b):
                    b = ObstacleState(x=b.x, y=b.y, radius=min(b.radius, fresh[b.id]), id=b.id,
                                      is_static=False, age=b.age)
                    changed = True
            kept.append(b)
        return dataclasses.replace(report, obstacles=kept) if changed else report

    def known_obstacles(self, now, grown=True):
        """Every obstacle of the last report extrapolated to ``now`` at constant velocity (at most
        over the timeout and the grace); with ``grown`` (what the controller constrains) its
        radius grown by the robot's own position uncertainty. The planner and the goal checks
        use the reported radii (the planner keeps its own clearance margin): a start-up pose
        covariance must not close a passage or refuse a goal."""
        report = self.report
        if report is None:
            return []
        o = self.options
        grow = self.robot_inflation() if grown else 0.0
        if now - report.received > o.obstacles_timeout_s:
            return grown_discs(report, now, o.stale_growth_speed_m_s, o.stale_growth_max_m, grow)
        dt = min(max(now - report.stamp, 0.0), o.obstacles_timeout_s)
        if dt == 0.0 and grow == 0.0:
            return list(report.obstacles)   # as reported (nobody mutates an ObstacleState)
        return [ObstacleState(x=b.x + b.vx * dt, y=b.y + b.vy * dt, vx=b.vx, vy=b.vy,
                              radius=b.radius + grow, id=b.id, is_static=b.is_static,
                              velocity_std=b.velocity_std, age=b.age + dt)
                for b in report.obstacles]

    def robot_inflation(self):
        """[m] how much the robot's own position uncertainty grows what the controller keeps
        clear: robot_uncertainty_sigmas x the largest std of the pose estimate's position
        covariance, capped at max_robot_inflation_m (0 without a covariance, e.g. the ideal
        feed). Every obstacle's radius grows by it, and the arena shrinks by it (the controller
        keeps the estimate that far inside, so the true centre stays inside the arena)."""
        if self.pose is None or not any(self.pose.position_covariance):
            return 0.0
        o = self.options
        return inflation(self.pose.position_covariance, o.robot_uncertainty_sigmas,
                         o.max_robot_inflation_m)

    def controller_obstacles(self, state, obstacles):
        """The controller's slots (``policy.controller_set``), fleet robots with fresh plans as
        their shared rows (``shared_avoidance.shared_rows``)."""
        return self._shared_slots(state, self._ranked_slots(state, obstacles))

    def _ranked_slots(self, state, obstacles):
        """The obstacles the threat ranking gives the controller's slots (policy.controller_set)."""
        s = self.settings
        return policy.controller_set(state[:2], obstacles, s.max_obstacles, s.robot_radius,
                                     s.d_safe, s.v_max, s.N * s.Ts)

    def _shared_slots(self, state, slots):
        """``slots`` with every fleet robot that has a fresh plan in its shared row (counted in
        shared_slots and counts['shared_rows'])."""
        s = self.settings
        now = self._last_now
        own = self._own_plan if is_fresh(self._own_plan, now, self.shared) else None
        shared = shared_rows(slots, self.fleet_plans, own, state[:2], now, s.N, s.Ts,
                             s.robot_radius, s.d_safe, self.robot_inflation(), self.shared)
        self.shared_slots = sum(1 for a, b in zip(slots, shared) if a is not b)
        self.counts['shared_rows'] += self.shared_slots
        return shared

    def receive_plan(self, plan: RobotPlan):
        """Another fleet robot's published plan (its own address and plans older than the
        one held are ignored). False when ignored."""
        if plan.address == self.address:
            return False
        held = self.fleet_plans.get(plan.address)
        if held is not None and held.stamp > plan.stamp:
            return False
        self.fleet_plans[plan.address] = plan
        return True

    def _controller_step(self, state, x_ref, obstacles):
        """(slots, StepResult): the controller's step with the threat ranking's obstacles in its
        QP slots (controller_obstacles) and every other known obstacle as ``more_obstacles``,
        which its applied-step check, least-violation search, fallback and escape still see."""
        ranked = self._ranked_slots(state, obstacles)
        slots = self._shared_slots(state, ranked)
        # the rest: what the ranking left out (a fleet robot in a shared row is not also a
        # further obstacle at full responsibility)
        taken = {id(o) for o in ranked}
        rest = [o for o in obstacles if id(o) not in taken]
        result = self.controller.step(state, x_ref, slots, previous_input=self.applied,
                                      arena_margin=self.robot_inflation(), more_obstacles=rest)
        return slots, result

    # -- the step -------------------------------------------------------------------------------

    def step(self, now, pose: Optional[PoseEstimate], report: Optional[ObstacleReport]):
        """One control period at time ``now`` [s] with the newest pose estimate and obstacle
        report received (None: none yet). Never raises: a failure becomes a stop with
        ``Reason.STEP_FAILED``."""
        now = float(now)
        if pose is not None:
            self.pose = pose
        if report is not None:
            self.report = self._left_the_room(report)
        self._last_now = now
        self._own_plan, self.plan = self.plan, None
        self.shared_slots = 0
        try:
            command = self._step(now)
        except Exception as error:   # never die with the wheels turning: hold and report
            self.counts['errors'] += 1
            self._log(logging.ERROR, 'step failed', now, 2.0,
                      'navigator: control step failed: %r; holding through the fallback search'
                      % (error,))
            command = self._failed_hold(now, '%s: %r' % (Reason.STEP_FAILED.text, error))
        if self._new_reference is not None:
            command.replanned, self._new_reference = self._new_reference, None
        self.applied, changed = base_executes(self.settings, self.applied, command.twist,
                                              self.settings.Ts)
        if changed:
            self.counts['base_limited'] += 1
        X = getattr(command.result, 'X', None)
        if self.address > 0 and X is not None and np.all(np.isfinite(X[:, :2])):
            s = self.settings
            self.plan = RobotPlan(address=self.address, stamp=now, period_s=s.Ts,
                                  radius=s.robot_radius, positions=np.array(X[:, :2]))
        return command

    def _stop_needed(self, now):
        """(Reason, text) why the controller cannot run at all, or None."""
        o = self.options
        if self.pose is None:
            return Reason.NO_POSE, Reason.NO_POSE.text
        age = now - self.pose.received
        if age > o.odometry_timeout_s:
            return Reason.POSE_STALE, '%s for %.1f s' % (Reason.POSE_STALE.text, age)
        if self.operator_stopped:
            return Reason.OPERATOR_STOP, Reason.OPERATOR_STOP.text
        if o.require_obstacles:
            if self.report is None:
                return Reason.NO_OBSTACLES, Reason.NO_OBSTACLES.text
            age = now - self.report.received
            if age > o.obstacles_timeout_s + o.obstacles_grace_s:
                return Reason.OBSTACLES_LOST, '%s for %.1f s' % (Reason.OBSTACLES_LOST.text, age)
        return None

    def _hold_needed(self, now):
        """(Reason, text) why the robot holds a set-point instead of tracking, or None."""
        o = self.options
        if o.require_obstacles and self.report is not None:
            age = now - self.report.received
            if age > o.obstacles_timeout_s:
                return Reason.OBSTACLES_STALE, '%s for %.1f s: holding with the last ' \
                    'obstacles' % (Reason.OBSTACLES_STALE.text, age)
        if self.report is not None:
            silent = self._silent_obstacle(now)
            if silent is not None:
                return Reason.OBSTACLE_SILENT, '%s: no fix of obstacle %d for %.1f s ' \
                    '(> %.1f s): holding until it reports again, its disc growing' % (
                        Reason.OBSTACLE_SILENT.text, silent.id, silent.age,
                        o.silent_obstacle_timeout_s)
            if o.require_every_obstacle_seen and self.report.never_reported:
                return Reason.OBSTACLES_UNSEEN, '%s: %s; holding until every configured ' \
                    'obstacle hedgehog has reported once' % (
                        Reason.OBSTACLES_UNSEEN.text,
                        ', '.join(str(a) for a in self.report.never_reported))
        if self.mode == Mode.STOPPED and self.rejection:
            return Reason.GOAL_REFUSED, self.rejection
        if self.reference is None:
            return Reason.NO_GOAL, Reason.NO_GOAL.text
        if self.mode == Mode.GOAL_REACHED:
            return Reason.GOAL_REACHED, Reason.GOAL_REACHED.text
        if self.pose.yaw_std > o.max_yaw_std_rad:
            return Reason.HEADING_UNCERTAIN, '%s (yaw std %.2f rad > %.2f rad)' % (
                Reason.HEADING_UNCERTAIN.text, self.pose.yaw_std, o.max_yaw_std_rad)
        if self.waits_for_start and self.mission_start is None:
            return Reason.WAITING_FOR_START, Reason.WAITING_FOR_START.text
        return None

    def _step(self, now):
        stop = self._stop_needed(now)
        if stop is not None:
            if stop[0].action == Action.STOP:
                return self._stop(now, *stop)
            return self._blind_hold(now, *stop)
        if self.stop_reason is not None:
            LOG.info('navigator: %s is over, resuming', self.stop_reason.text)
            self.stop_reason = None
            self.controller.reset()
        state = np.array(self.pose.state, dtype=float)
        self._watch_estimate(now, state)
        obstacles = self.known_obstacles(now)
        if self.mode == Mode.GOAL_REACHED:
            self._watch_arrival(now, state)
        hold = self._hold_needed(now)
        if hold is None or hold[0] != Reason.HEADING_UNCERTAIN:
            self.acquisition.reset()
        elif self.options.heading_acquisition and self.mode in (
                Mode.SETPOINT, Mode.TRAJECTORY, Mode.STALLED):
            s = self.settings
            u = self.acquisition.command(now, state, obstacles, s.robot_radius, s.d_safe,
                                         s.arena)
            if u is not None:
                return self._acquire(now, state, obstacles, u, hold[1])
            hold = (hold[0], '%s; %s' % (hold[1], self.acquisition.reason))
        if hold is not None:
            return self._hold(now, state, obstacles, *hold)
        return self._track(now, state, obstacles)

    def _silent_obstacle(self, now):
        """The oldest obstacle whose last fix is older than silent_obstacle_timeout_s at ``now``
        and that can reach the robot within the horizon, else None. Reach: its (grown) safety
        circle, growing at its velocity_std (the tracker's silent growth speed), comes within
        what the robot can drive at v_max (``policy.reachable_clearance`` <= 0): a hedgehog
        that went silent far away stays a disc in the barrier and the planner, but does not
        stop the robot. Nor does one whose last fix lies outside the arena (the robot-centre
        bounds): it went silent leaving the room the robot works in (e.g. out of the beacons'
        map), where the robot never drives; its disc still constrains the barrier."""
        dt = max(now - self.report.stamp, 0.0)
        s = self.settings
        state = self.pose.state
        silent = [b for b in self.report.obstacles if not b.is_static and
                  b.age + dt > self.options.silent_obstacle_timeout_s and self._in_arena(b) and
                  policy.reachable_clearance(state[:2], b, s.robot_radius, s.d_safe,
                                             s.v_max + b.velocity_std, s.N * s.Ts) <= 0.0]
        if not silent:
            return None
        oldest = max(silent, key=lambda b: b.age)
        return ObstacleState(**dict(oldest.__dict__, age=oldest.age + dt))

    def _watch_estimate(self, now, state):
        """A pose estimate that jumps farther than the robot can drive (the estimator
        re-initialised or relocated) re-anchors a hold: the robot holds where it is, not where a
        wrong estimate put it when the hold began."""
        last = self._last_state
        self._last_state = (now, state)
        if last is None or self.hold_pose is None:
            return
        reach = self.settings.v_max * 2.0 * max(now - last[0], self.settings.Ts) + \
            ESTIMATE_JUMP_MARGIN_M
        jump = math.hypot(state[0] - last[1][0], state[1] - last[1][1])
        if jump > reach:
            LOG.warning('navigator: the pose estimate jumped %.2f m; holding where the robot is',
                        jump)
            self.hold_pose = None

    def _watch_arrival(self, now, state):
        """After arrival: pushed farther than goal_leave_distance_m off the goal, drive back."""
        goal = self.reference.final_pose()
        distance = math.hypot(state[0] - goal[0], state[1] - goal[1])
        if distance > self.options.goal_leave_distance_m:
            self.counts['pushed_off'] += 1
            LOG.warning('navigator: pushed %.2f m off the goal (%s): driving back', distance,
                        self.reference_label)
            self.mode = Mode.SETPOINT if self._drives_to_goal() else Mode.TRAJECTORY
            self.goal_reported = False
            self.progress.reset(now)
            if self.path_layer is not None and self.path_goal is not None:
                self.path_layer.reset()   # plan again from where the robot was pushed to

    def _acquire(self, now, state, obstacles, u, text):
        """A heading-acquisition move: straight ahead in the body frame, without the controller
        (whose barrier would use the unknown heading); heading_acquisition.disc_is_clear checked
        that every pose the move can reach is outside every safety circle."""
        self._pause(now)
        self.hold_pose = None   # a hold after the move holds where the move ended
        self.counts['acquisition_steps'] += 1
        return NavigationCommand(
            twist=np.asarray(u, dtype=float), mode=self.mode, reason=Reason.HEADING_ACQUISITION,
            text='%s: %s' % (text, self.acquisition.reason), level=Level.WARN, state=state,
            obstacles=obstacles, distance_to_goal=self._distance_to_goal(state, None))

    def _enter_stop(self, now, reason, text, action):
        if reason != self.stop_reason:
            if reason.stale_input:
                self.counts['stale_stops'] += 1
            self.stop_reason = reason
        if reason.stale_input:
            self._log(logging.ERROR, reason, now, 2.0,
                      'navigator: %s. %s until it continues.' % (text, action))
        elif reason in (Reason.NO_POSE, Reason.NO_OBSTACLES):   # start-up: not an error yet
            self._log(logging.INFO, reason, now, 10.0,
                      'navigator: waiting for inputs (%s); %s' % (text, action.lower()))
        self._pause(now)
        self.hold_pose = None

    def _stop(self, now, reason, text):
        """Zero command without the controller (only an unknown pose, the operator stop)."""
        self._enter_stop(now, reason, text, 'Commanding zero')
        state = None if self.pose is None else np.array(self.pose.state, dtype=float)
        return NavigationCommand(twist=np.zeros(3), mode=Mode.STOPPED, reason=reason, text=text,
                                 level=reason.level, state=state,
                                 distance_to_goal=self._distance_to_goal(state, None))

    def _blind_hold(self, now, reason, text):
        """Hold the current estimate through the controller's barrier while the obstacles are
        not known (mode STOPPED): before the first /obstacles with the configured static
        obstacles; with the array lost, with the grown discs of its last report."""
        self._enter_stop(now, reason, text, 'Holding with the barrier')
        state = np.array(self.pose.state, dtype=float)
        obstacles = list(self.static_obstacles) if self.report is None \
            else self.known_obstacles(now)
        x_ref = np.tile(state, (self.settings.N + 1, 1))
        slots, result = self._controller_step(state, x_ref, obstacles)
        self.counts['holds'] += 1
        return self._command(state, obstacles, slots, result, x_ref, Mode.STOPPED, reason, text)

    def _failed_hold(self, now, text):
        """A step that raised: the input the controller's fallback search picks from the
        current estimate among the known obstacles (zero when standing still is safe), cone
        limited; zero only when that fails too (e.g. a non-finite estimate)."""
        self._pause(now)
        self.hold_pose = None
        self.stop_reason = Reason.STEP_FAILED
        state, safety, twist, obstacles = None, 'none', np.zeros(3), []
        try:
            state = np.array(self.pose.state, dtype=float)
            obstacles = self.known_obstacles(now) if self.report is not None \
                else list(self.static_obstacles)
            s = self.settings
            # fallback_search's rows (x, y, vx, vy, radius, enabled, velocity_std): every known
            # obstacle, not only the controller's slots
            rows = np.array([(b.x, b.y, b.vx, b.vy, b.radius, 1.0, b.velocity_std)
                             for b in obstacles], dtype=float).reshape(-1, 7)
            u, kind, _ = fallback_search(state, rows, s, 1.0 if s.controller == 'mpc-dc'
                                         else s.gamma, previous=self.applied)
            u = np.asarray(u, dtype=float)
            if u.shape == (3,) and np.all(np.isfinite(u)) and np.all(np.isfinite(state)):
                twist, _ = self.cone_limited(state, u, obstacles)
                safety = SEARCH_SAFETY.get(kind, 'unsafe')
                text = '%s; fallback search: %s' % (text, kind)
        except Exception as error:   # nothing else to do: zero, reported
            text = '%s; the fallback search failed too (%r): zero command' % (text, error)
        level = max(Reason.STEP_FAILED.level, SAFETY_LEVELS.get(safety, Level.WARN))
        return NavigationCommand(twist=twist, mode=Mode.STOPPED, reason=Reason.STEP_FAILED,
                                 text=text, level=level, safety=safety, state=state,
                                 obstacles=obstacles,
                                 distance_to_goal=self._distance_to_goal(state, None))

    def cone_limited(self, state, u, obstacles):
        """(twist, note) for the command ``u`` while the heading is uncertain (yaw std >
        max_yaw_std_rad; else ``u`` unchanged): the body translation is kept only if, for every
        heading in the cone theta +- (heading_cone_sigmas * yaw std + |omega| Ts), capped at pi,
        the step satisfies the one-step D-CBF h(x+) >= (1 - gamma) h(x) for every obstacle and
        does not leave the arena farther; else the largest of CONE_SCALES that does, down to
        rotation only (rotation in place cannot change a round robot's clearance). The worst
        heading is exact: the distance to a point is monotone in the angle from it, so it is the
        cone's heading nearest the direction to the obstacle."""
        o, s = self.options, self.settings
        yaw_std = self.pose.yaw_std if self.pose is not None else math.inf
        if not yaw_std > o.max_yaw_std_rad:
            return u, ''
        half = math.pi if not math.isfinite(yaw_std) else \
            min(o.heading_cone_sigmas * yaw_std + abs(float(u[2])) * s.Ts, math.pi)
        gamma = 1.0 if s.controller == 'mpc-dc' else s.gamma
        for scale in CONE_SCALES:
            v = np.asarray(u[:2], dtype=float) * scale
            if scale == 0.0 or translation_safe(state, v, half, obstacles, s, gamma):
                break
        twist = np.array([v[0], v[1], float(u[2])])
        if scale == 1.0:
            return twist, ''
        return twist, 'translation x%.3g: safe for every heading within +-%.0f deg' % (
            scale, math.degrees(half))

    def _hold_setpoint(self, state):
        """The pose held: the goal once reached, else the pose where the hold began. Within the
        goal tolerance of it the set-point is the current pose, so the robot does not chase
        localisation noise and only the barrier moves it."""
        if self.mode == Mode.GOAL_REACHED and self.reference is not None:
            target = np.asarray(self.reference.final_pose(), dtype=float)
        else:
            if self.hold_pose is None:
                self.hold_pose = np.array(state, dtype=float)
            target = self.hold_pose
        if self._within_tolerance(state, target):
            return np.array(state, dtype=float)
        return target

    def _within_tolerance(self, state, target):
        return math.hypot(state[0] - target[0], state[1] - target[1]) <= \
            self.goal_tolerance_m and \
            abs(angle_difference(state[2], target[2])) <= self.goal_tolerance_rad

    def _hold(self, now, state, obstacles, reason, text):
        """Hold a set-point with the D-CBF constraints active (see _hold_setpoint)."""
        self._pause(now)
        # With an uncertain heading the robot never drives back to an earlier pose: every body
        # command would go in an unknown direction; it holds where it is, barrier active.
        setpoint = state.copy() if reason == Reason.HEADING_UNCERTAIN \
            else self._hold_setpoint(state)
        x_ref = np.tile(setpoint, (self.settings.N + 1, 1))
        slots, result = self._controller_step(state, x_ref, obstacles)
        self.counts['holds'] += 1
        mode = self.mode if self.reference is not None or self.rejection else Mode.IDLE
        return self._command(state, obstacles, slots, result, x_ref, mode, reason, text)

    def _track(self, now, state, obstacles):
        self.hold_pose = None
        if self.mission_start is None:
            self.mission_start = now
        self._resume(now)
        t = max(now - self.mission_start, 0.0)
        s = self.settings
        nominal = None   # what the path layer sees: every obstacle at its reported radius
        if self.path_goal is not None and self.path_layer is not None:
            nominal = self.known_obstacles(self._last_now, grown=False)
            if not self._follow_path_layer(t, state, nominal):
                return self._hold(now, state, obstacles, Reason.GOAL_REFUSED, self.rejection)
        x_ref = self._tracked(t, state, nominal).sample(t, s.Ts, s.N + 1)
        slots, result = self._controller_step(state, x_ref, obstacles)
        self.counts['steps'] += 1
        final = self.reference.final_pose()
        finished = math.isinf(self.reference.duration()) or self.reference.is_finished(t)
        if finished and self._within_tolerance(state, final):
            self.mode = Mode.GOAL_REACHED
            self.covered_since = None
            if not self.goal_reported:
                self.goal_reported = True
                LOG.info('navigator: goal reached (%s) at (%.3f, %.3f, %.3f rad) after %.1f s; '
                         'holding it with the barrier active', self.reference_label, state[0],
                         state[1], state[2], t)
        reason, text = Reason.NONE, ''
        if self.mode != Mode.GOAL_REACHED and self._drives_to_goal():
            reason, text = self._goal_watch(now, state, obstacles, final)
            if reason != Reason.NONE:
                self.mode = Mode.STALLED
            elif self.mode == Mode.STALLED:
                self.mode = Mode.SETPOINT   # progress again
        return self._command(state, obstacles, slots, result, x_ref, self.mode, reason, text)

    def _tracked(self, t, state, nominal):
        """The reference the MPC tracks: the current one, except that a path-layer goal is tracked
        by line of sight (``line_of_sight``, ``reference.SightReference``): the farthest point of
        the planned path in free sight past the static obstacles (and the movers the last stall
        replan parked), the bare goal once the goal is in sight, then the path beyond the target
        at v_max. The path reference alone (speed_fraction v_max, waiting for the robot's
        progress) would keep the robot behind a slow mover on the path, where a target ahead lets
        the candidates pass it. When less than ``SIGHT_AHEAD_MIN_M`` of the path ahead is in
        sight (a mover pushed the robot to the other side of a static obstacle than its path
        takes), the path layer replans from the robot (reason 'sight', at most once a second).
        ``nominal``: the obstacles the path layer saw this step (None without a path layer)."""
        layer = self.path_layer
        if nominal is None or not layer.settings.line_of_sight or \
                not isinstance(self.reference, ProgressPathReference):
            return self.reference
        statics = policy.statics(nominal)
        sight = self._sight(state, statics)
        if sight.target_s is None or (not sight.goal_in_sight and sight.target_s
                                      - self.reference.s_anchor < SIGHT_AHEAD_MIN_M):
            if layer.replan(t, state, statics, 'sight', moving_obstacles=policy.movers(nominal)):
                self.counts['replans'] += 1
                self.reference = layer.reference
                self._new_reference = (self.reference, t)
                LOG.info('navigator: path layer replanned from the robot (the path ahead was out '
                         'of sight): %.2f m to the goal', layer.status.remaining_m)
                if not isinstance(self.reference, ProgressPathReference):
                    return self.reference
                sight = self._sight(state, statics)
        return sight

    def _sight(self, state, statics):
        s, layer = self.settings, self.path_layer
        blocking = list(statics) + layer.parked
        reach = s.robot_radius + s.d_safe + layer.settings.sight_margin_m
        discs = (np.array([(o.x, o.y) for o in blocking], dtype=float).reshape(-1, 2),
                 np.array([o.radius + reach for o in blocking], dtype=float))
        return SightReference(self.reference, state[:2], discs, s.v_max)

    def _drives_to_goal(self):
        """A goal pose (bare, or along the path layer's path), not a time-parameterised path."""
        return self.path_goal is not None or math.isinf(self.reference.duration())

    def _goal_watch(self, now, state, obstacles, goal):
        """(Reason, text) of a goal that makes no progress: taken by an obstacle for
        goal_taken_s, or stalled (the path layer's watch, else the progress watch)."""
        hit = policy.covering(goal, obstacles, self.settings.robot_radius, self.settings.d_safe)
        if hit is None:
            self.covered_since = None
        else:
            if self.covered_since is None:
                self.covered_since = now
            if now - self.covered_since >= self.options.goal_taken_s:
                obstacle, distance, needed = hit
                return Reason.GOAL_TAKEN, '%s: obstacle %d is %.2f m from the goal (its safety ' \
                    'circle needs %.2f m); waiting, barrier active' % (
                        Reason.GOAL_TAKEN.text, obstacle.id, distance, needed)
        if self.path_goal is not None and self.path_layer is not None:
            if self.path_layer.status.state == STATE_STALLED:
                return Reason.STALLED, '%s: %s' % (Reason.STALLED.text,
                                                   self.path_layer.status.reason)
            return Reason.NONE, ''
        remaining = math.hypot(state[0] - goal[0], state[1] - goal[1])
        if self.progress.update(now, remaining):
            return Reason.STALLED, '%s: no progress toward the goal for %.1f s (%.2f m left)' % (
                Reason.STALLED.text, self.progress.waited(now), remaining)
        return Reason.NONE, ''

    def _follow_path_layer(self, t, state, nominal):
        """Update the path layer for this step with ``nominal`` (every known obstacle at its
        reported radius); the reference becomes its path. False (and the goal refused) when it
        finds no collision-free path."""
        layer = self.path_layer
        replans = layer.status.replans
        reference = layer.update(t, state, policy.statics(nominal), self.path_goal,
                                 policy.movers(nominal))
        if reference is None:
            self._refuse_goal(layer.status.reason or 'no collision-free path', self.path_goal)
            return False
        if layer.status.replans != replans:
            self.counts['replans'] += 1
            LOG.info('navigator: path layer planned (%s): %.2f m to the goal',
                     layer.status.last_replan_reason, layer.status.remaining_m)
            self._new_reference = (reference, t)
        # The mode stays SETPOINT: the robot drives to a goal pose, along a planned path.
        self.reference = reference
        return True

    def _command(self, state, obstacles, slots, result, x_ref, mode, reason, text):
        if getattr(result, 'overrun', False):
            self.counts['overruns'] += 1
            self._log(logging.WARNING, 'overrun', None, 2.0,
                      'navigator: the QP step overran its time limit (%s); %d overruns so far'
                      % (result.status, self.counts['overruns']))
        if not result.success:
            self.counts['fallbacks'] += 1
            self._log(logging.WARNING, 'fallback', None, 2.0,
                      'navigator: solver failed (%s), fallback %s; %d fallbacks so far'
                      % (result.status, result.fallback, self.counts['fallbacks']))
        u = np.asarray(result.u, dtype=float)
        if u.shape != (3,) or not math.isfinite(u[0] + u[1] + u[2]):
            self.counts['failures'] += 1
            u = np.zeros(3)
        u, note = self.cone_limited(state, u, obstacles)
        if note:
            self.counts['cone_limited'] += 1
            text = '%s; %s' % (text, note) if text else note
        safety = str(result.safety)
        level = max(reason.level, SAFETY_LEVELS.get(safety, Level.WARN))
        return NavigationCommand(twist=u, mode=mode, reason=reason, text=text, level=level,
                                 safety=safety, result=result, x_ref=x_ref, state=state,
                                 obstacles=obstacles, controller_obstacles=slots,
                                 distance_to_goal=self._distance_to_goal(state, x_ref, mode))

    def _distance_to_goal(self, state, x_ref, mode=None):
        if state is None or self.reference is None:
            return math.nan
        target = x_ref[0] if x_ref is not None and mode == Mode.TRAJECTORY \
            else self.reference.goal if hasattr(self.reference, 'goal') \
            else self.reference.final_pose()
        return math.hypot(state[0] - target[0], state[1] - target[1])

    # -- trajectory clock -----------------------------------------------------------------------

    def _pause(self, now):
        if self.paused_since is None and self.mission_start is not None and \
                self.mode == Mode.TRAJECTORY:
            self.paused_since = now

    def _resume(self, now):
        # A trajectory's clock pauses while the robot is not tracking it: it resumes where it
        # stopped instead of chasing a reference that ran on (and cutting corners to catch up).
        if self.paused_since is not None and self.mission_start is not None:
            self.mission_start += now - self.paused_since
        self.paused_since = None

    def _log(self, level, key, now, period, message):
        """Log at most once per ``period`` [s] of the navigator's clock per key."""
        now = self._last_now if now is None else now
        last = self._throttle.get(key)
        if last is None or now - last >= period or now < last:
            self._throttle[key] = now
            LOG.log(level, message)


def grown_discs(report, now, growth_speed_m_s, growth_max_m, robot_inflation_m=0.0):
    """The obstacles of a stale report at ``now`` [s]: each moving one a still disc at its last
    reported position whose radius grows by max(growth_speed_m_s, its own speed) times the
    report's age (at most growth_max_m [m]), so it covers wherever the obstacle may have gone at
    that speed, its constant-velocity prediction included; static ones unchanged. Every radius
    plus ``robot_inflation_m`` (the robot's own position uncertainty)."""
    age = max(float(now) - report.stamp, 0.0)
    result = []
    for b in report.obstacles:
        grow = 0.0 if b.is_static else min(max(growth_speed_m_s, math.hypot(b.vx, b.vy)) * age,
                                            growth_max_m)
        result.append(ObstacleState(x=b.x, y=b.y, vx=0.0, vy=0.0,
                                    radius=b.radius + grow + robot_inflation_m, id=b.id,
                                    is_static=b.is_static, velocity_std=0.0,
                                    age=b.age + age))
    return result


def translation_safe(state, v, half, obstacles, settings, gamma):
    """True when the body translation ``v`` (v_long, v_lat) [m/s] held for Ts satisfies, for
    every heading within ``half`` [rad] of state[2], the one-step D-CBF condition for every
    obstacle (moving at its velocity) and does not take the robot farther out of the arena
    (see Navigator.cone_limited)."""
    s = settings
    length = s.Ts * math.hypot(v[0], v[1])
    if length == 0.0:
        return True
    px, py = float(state[0]), float(state[1])
    course = float(state[2]) + math.atan2(v[1], v[0])

    def worst(direction):   # the cone's course nearest ``direction``
        return course + min(max(angle_difference(direction, course), -half), half)

    for b in obstacles:
        ox, oy = b.x + s.Ts * b.vx, b.y + s.Ts * b.vy
        reach = s.robot_radius + s.d_safe + b.radius
        h = (px - b.x) ** 2 + (py - b.y) ** 2 - reach ** 2
        psi = worst(math.atan2(oy - py, ox - px))
        h_next = (px + length * math.cos(psi) - ox) ** 2 + \
            (py + length * math.sin(psi) - oy) ** 2 - reach ** 2
        if h_next < (1.0 - gamma) * h - 1e-12:
            return False
    x_min, x_max, y_min, y_max = s.arena
    for direction, along, bound in ((0.0, px, x_max), (math.pi, -px, -x_min),
                                    (0.5 * math.pi, py, y_max), (-0.5 * math.pi, -py, -y_min)):
        outward = length * math.cos(worst(direction) - direction)   # the most, over the cone
        if outward > 0.0 and along + outward > bound + 1e-9:
            return False
    return True


def base_executes(settings, previous, command, period):
    """(twist, changed): the body twist base_node executes ``period`` [s] after receiving
    ``command`` while executing ``previous`` (v_long, v_lat, omega), with the real mecanum_base
    functions: saturate (one factor above max_wheel_speed) and limit_acceleration (the change of
    all wheels scaled by one factor to at most max_wheel_accel per second; the base applies it per
    tick, which over ``period`` moves along the same straight line by the same amount).
    ``changed``: the base rescaled or rate-limited the command (a certified one never is).
    ``settings``: the controller's (geometry and limits: the robot description's)."""
    geometry = MecanumGeometry(settings.wheel_radius, settings.half_wheelbase,
                               settings.half_track, settings.max_wheel_speed,
                               settings.max_wheel_accel)
    before = inverse_kinematics(geometry, *(float(v) for v in previous))
    target, factor = saturate(inverse_kinematics(geometry, *(float(v) for v in command)),
                              geometry.max_wheel_speed_rad_s)
    wheels, _ = limit_acceleration(before, target, geometry.max_wheel_accel_rad_s2, period)
    # Certified: the first tick passes the whole change (what the MPC's rate rows allow).
    _, ramped = limit_acceleration(before, target, geometry.max_wheel_accel_rad_s2,
                                   1.0 / settings.base_rate_hz)
    return forward_kinematics(geometry, wheels), bool(factor < 1.0 or ramped)


__all__ = ['base_executes', 'NavigationCommand', 'Navigator', 'ObstacleReport', 'PoseEstimate', 'ProgressWatch',
           'grown_discs', 'translation_safe']

