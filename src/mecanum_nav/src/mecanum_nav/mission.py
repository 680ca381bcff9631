"""ROS-free mission judging for mission_monitor: when a live run is done, progress lines, and the
final verdict (success criteria of ``make sim`` and the integration tests).

Done: the ground-truth pose stays within the goal tolerance of the reference's final pose (after
the reference's duration, for trajectories, and not before ``min_duration_s``) for ``settle_s``, or
the time limit passes. ``min_duration_s`` judges missions that start at the goal (a parked robot
that must yield to an obstacle and come back): the robot must be at its goal at that time.
Success: reached, no collision (physical clearance from ground truth > 0 throughout), and the
minimum clearance >= d_safe - ``clearance_tolerance_m``.
"""
import math

import numpy as np

from mecanum_common.conversions import angle_difference


class MissionJudge:
    def __init__(self, reference, goal_tolerance_m, goal_tolerance_rad, time_limit_s,
                 settle_s=0.5, d_safe=0.03, clearance_tolerance_m=0.02, min_duration_s=0.0):
        self.reference = reference
        self.final = np.asarray(reference.final_pose(), dtype=float)
        self.is_setpoint = math.isinf(reference.duration())
        self.goal_tolerance_m = goal_tolerance_m
        self.goal_tolerance_rad = goal_tolerance_rad
        self.time_limit_s = time_limit_s
        self.settle_s = settle_s
        self.d_safe = d_safe
        self.clearance_tolerance_m = clearance_tolerance_m
        self.min_duration_s = min_duration_s
        self.at_goal_since = None
        self.reached_at = None
        self.min_clearance = math.inf
        self.collision = False
        self.outcome = None   # 'reached' | 'timeout'

    def distance_to_goal(self, x):
        return math.hypot(x[0] - self.final[0], x[1] - self.final[1])

    def at_goal(self, t, x):
        finished = self.is_setpoint or self.reference.is_finished(t)
        return finished and self.distance_to_goal(x) <= self.goal_tolerance_m and \
            abs(angle_difference(x[2], self.final[2])) <= self.goal_tolerance_rad

    def update(self, t, x, clearances=()):
        """One ground-truth sample; returns the outcome once done, else None."""
        for clearance in clearances:
            if math.isfinite(clearance):
                self.min_clearance = min(self.min_clearance, clearance)
                if clearance <= 0.0:
                    self.collision = True
        if self.outcome is not None:
            return self.outcome
        if self.at_goal(t, x):
            if self.at_goal_since is None:
                self.at_goal_since = t
            if t - self.at_goal_since >= self.settle_s and t >= self.min_duration_s:
                self.reached_at = self.at_goal_since
                self.outcome = 'reached'
        else:
            self.at_goal_since = None
        if self.outcome is None and t >= self.time_limit_s:
            self.outcome = 'timeout'
        return self.outcome

    def progress_line(self, t, x):
        clearance = 'none' if math.isinf(self.min_clearance) else '%.3f m' % self.min_clearance
        if self.is_setpoint:
            where = 'distance to goal %.2f m' % self.distance_to_goal(x)
        else:
            duration = self.reference.duration()
            where = 'path progress %3.0f %%, distance to end %.2f m' % (
                100.0 * min(t / duration, 1.0), self.distance_to_goal(x))
        return 't = %5.1f s  %s  min clearance %s' % (t, where, clearance)

    def verdict(self):
        """dict(success, reasons, ...) for the summary."""
        reasons = []
        if self.outcome != 'reached':
            reasons.append('goal not reached within %.1f s' % self.time_limit_s)
        if self.collision:
            reasons.append('collision (physical clearance <= 0)')
        limit = self.d_safe - self.clearance_tolerance_m
        if math.isfinite(self.min_clearance) and self.min_clearance < limit:
            reasons.append('minimum clearance %.3f m below d_safe - %.2f m = %.3f m' % (
                self.min_clearance, self.clearance_tolerance_m, limit))
        return dict(success=not reasons, reasons=reasons, outcome=self.outcome or 'running',
                    time_to_goal_s=self.reached_at,
                    min_clearance_m=None if math.isinf(self.min_clearance) else
                    self.min_clearance, collision=self.collision,
                    clearance_limit_m=limit)


OUTCOMES = ('reached', 'refused', 'stalled', 'not_reached')


def run_outcome(reached, mode_label, status_text=''):
    """One word for how a run ended, the same offline and through the graph: 'reached' (judged
    on ground truth), else from the navigator's last mode ('refused': stopped with the goal
    rejected; 'stalled'), else 'not_reached'."""
    if reached:
        return 'reached'
    if mode_label == 'stopped' and 'goal rejected' in (status_text or ''):
        return 'refused'
    if mode_label == 'stalled':
        return 'stalled'
    return 'not_reached'



class RobotPairs:
    """Robot-robot clearance of a fleet from ground truth: ``||p_i - p_j|| - r_i - r_j`` for every
    pair, its minimum [m] (inf with one robot) and the contact events (a pair starting to touch,
    clearance < 0, counts once until it separates)."""

    def __init__(self, radii):
        self.radii = list(radii)
        self.min_clearance = math.inf
        self.contacts = 0
        self._touching = set()

    def update(self, positions):
        """positions: each robot's (x, y), in the order of ``radii``."""
        for i in range(len(positions)):
            for j in range(i):
                gap = math.hypot(positions[i][0] - positions[j][0],
                                 positions[i][1] - positions[j][1]) - self.radii[i] - self.radii[j]
                self.min_clearance = min(self.min_clearance, gap)
                if gap < 0.0 and (i, j) not in self._touching:
                    self.contacts += 1
                    self._touching.add((i, j))
                elif gap >= 0.0:
                    self._touching.discard((i, j))


def fleet_metrics(per_robot, pair_min, pair_collisions, arrived, t_end):
    """The fleet's metrics (offline.fleet and mission_monitor alike): ``robots`` (name ->
    single-robot metrics, with ``deadlocked`` when known), the smallest robot-robot clearance [m]
    (None with one robot), the robot-robot contact events, whether every robot arrived, how many
    did, the deadlocked robots (offline.fleet.is_deadlocked), and the makespan [s] (when the last
    robot arrived and stayed; None if one did not)."""
    reached = all(m['reached'] for m in per_robot.values())
    deadlocked = sorted(name for name, m in per_robot.items() if m.get('deadlocked'))
    return {
        'robots': per_robot,
        'all_reached': bool(reached),
        'robots_arrived': sum(1 for m in per_robot.values() if m['reached']),
        'deadlocked_robots': deadlocked,
        'deadlock': bool(deadlocked),
        'min_robot_robot_clearance_m': None if not math.isfinite(pair_min) else round(pair_min, 6),
        'robot_robot_collisions': int(pair_collisions),
        'makespan_s': round(max(a for a in arrived), 3)
        if reached and all(a is not None for a in arrived) else None,
        'simulated_time_s': round(t_end, 3),
    }
