"""ROS-free geometry and colour decisions behind the RViz markers of the navigation nodes.

The rospy side (``marker_msgs.py``) only copies these numbers into visualization_msgs. Keeping
the decisions here makes them testable without a ROS master: which colour a safety circle gets,
where the robot footprint's corners are, how the predicted obstacle positions fade, what the text
panel says.

Barrier state of one obstacle over the predicted horizon (colour of its safety circle):

* ``violated`` (red): some predicted barrier value is below ``-violation_tolerance`` or the
  constraint's slack was used (the plan enters the safety circle),
* ``active`` (orange): the D-CBF constraint is active (at equality) somewhere in the horizon,
* ``inactive`` (green): the constraint does not shape the plan.
"""
import math

import numpy as np

from mecanum_base.robot import robot_description

# Marker namespaces; rviz/mecanum_nav.rviz enables exactly these (tests check both sides).
NS_ARENA = 'arena'
NS_FOOTPRINT = 'robot_footprint'
NS_SAFETY = 'safety_circles'
NS_PREDICTED_OBSTACLES = 'predicted_obstacles'
NS_STATUS_TEXT = 'status_text'
NS_GOAL = 'goal'
NS_CANDIDATES = 'homotopy_candidates'
CONTROLLER_NAMESPACES = (NS_ARENA, NS_FOOTPRINT, NS_SAFETY, NS_PREDICTED_OBSTACLES,
                         NS_STATUS_TEXT, NS_GOAL, NS_CANDIDATES)
CONDITIONAL_NAMESPACES = (NS_CANDIDATES,)   # drawn only with homotopy_candidates > 1 near obstacles
NS_OBSTACLE_DISCS = 'obstacle_discs'
NS_OBSTACLE_INFLATION = 'obstacle_inflation'
NS_OBSTACLE_LABELS = 'obstacle_labels'
NS_HEDGE_FIXES = 'hedgehog_fixes'
NS_GROUND_TRUTH = 'ground_truth_obstacles'   # sim_obstacles (simulation only)
TRACKER_NAMESPACES = (NS_OBSTACLE_DISCS, NS_OBSTACLE_INFLATION, NS_OBSTACLE_LABELS,
                      NS_HEDGE_FIXES)

INACTIVE = 'inactive'
ACTIVE = 'active'
VIOLATED = 'violated'

# RGBA in [0, 1]
COLOURS = {
    INACTIVE: (0.10, 0.75, 0.20, 0.9),
    ACTIVE: (1.00, 0.55, 0.00, 1.0),
    VIOLATED: (0.90, 0.05, 0.05, 1.0),
    'obstacle_static': (0.35, 0.35, 0.40, 0.9),
    'obstacle_moving': (0.20, 0.35, 0.90, 0.9),
    'inflation': (0.20, 0.35, 0.90, 0.25),
    'footprint': (0.95, 0.95, 0.10, 1.0),
    'arena': (0.8, 0.8, 0.8, 1.0),
    'goal': (0.75, 0.10, 0.85, 0.9),
    'text': (1.0, 1.0, 1.0, 1.0),
    'prediction': (0.20, 0.35, 0.90, 1.0),
    'candidate_chosen': (0.10, 0.90, 0.30, 1.0),
    'candidate_other': (0.60, 0.60, 0.60, 0.6),
    'candidate_infeasible': (0.90, 0.30, 0.30, 0.5),
    'fix_robot': (1.0, 0.3, 0.3, 0.9),
    'fix_other': (0.3, 0.8, 1.0, 0.9),
}


def usable_fix(x, y, flags):
    """A raw Marvelmind fix is drawn only when its coordinates are available and finite."""
    return not (int(flags) & 0x01) and math.isfinite(x) and math.isfinite(y)


def barrier_state(min_h, active, slack_used=False, violation_tolerance=1e-4):
    """State of one obstacle's barrier over the horizon (see the module docstring)."""
    if slack_used or (min_h is not None and math.isfinite(min_h) and
                      min_h < -violation_tolerance):
        return VIOLATED
    if active:
        return ACTIVE
    return INACTIVE


def barrier_states(h, active, slack, slack_tolerance=1e-6, violation_tolerance=1e-4):
    """Per-obstacle states from a StepResult-like ``h`` (N+1, M), ``active`` (M,), ``slack``.

    ``slack`` may be per obstacle (M,), per step and obstacle (N, M) / (N+1, M), or anything
    else (then only its maximum counts, for every obstacle).
    """
    h = np.asarray(h, dtype=float)
    if h.ndim != 2 or h.shape[1] == 0:
        return []
    m = h.shape[1]
    active = np.asarray(active, dtype=bool).reshape(-1)
    if active.size != m:
        active = np.zeros(m, dtype=bool)
    slack = np.asarray(slack if slack is not None else [], dtype=float)
    if slack.ndim == 1 and slack.size == m:
        slack_used = slack > slack_tolerance
    elif slack.ndim == 2 and slack.shape[1] == m:
        slack_used = np.max(slack, axis=0) > slack_tolerance
    else:
        used = slack.size > 0 and float(np.nanmax(slack)) > slack_tolerance
        slack_used = np.full(m, used)
    return [barrier_state(float(np.min(h[:, j])), bool(active[j]), bool(slack_used[j]),
                          violation_tolerance) for j in range(m)]


def safety_radius(obstacle_radius, robot_radius, d_safe):
    """Radius of the safety circle around an obstacle centre: r + r_obs + d_safe [m]."""
    return obstacle_radius + robot_radius + d_safe


def circle_points(cx, cy, radius, segments=48):
    """Closed polygon (segments + 1 points) approximating a circle."""
    angles = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    return [(cx + radius * math.cos(a), cy + radius * math.sin(a)) for a in angles]


def footprint_points(x, y, theta, length=None, width=None):
    """Closed rectangle (5 points, map frame) of the robot frame at pose (x, y, theta); length
    (along base_link x) and width [m] default to the robot description's footprint."""
    robot = robot_description()
    length = robot.footprint_length_m if length is None else length
    width = robot.footprint_width_m if width is None else width
    c, s = math.cos(theta), math.sin(theta)
    half_l, half_w = 0.5 * length, 0.5 * width
    corners = [(half_l, half_w), (-half_l, half_w), (-half_l, -half_w), (half_l, -half_w)]
    points = [(x + c * px - s * py, y + s * px + c * py) for px, py in corners]
    return points + [points[0]]


def arena_points(arena, grow=0.0):
    """Closed rectangle of the arena (x_min, x_max, y_min, y_max), grown by ``grow`` [m].

    The controller's arena bounds the robot centre; ``grow`` = robot radius draws the outline
    the robot body may reach instead.
    """
    x_min, x_max, y_min, y_max = [float(v) for v in arena]
    x_min, y_min, x_max, y_max = x_min - grow, y_min - grow, x_max + grow, y_max + grow
    return [(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max), (x_min, y_min)]


def fade_alpha(k, n, alpha_first=0.6, alpha_last=0.08):
    """Opacity of the k-th predicted position (k = 1..n): linear fade from first to last."""
    if n <= 1:
        return alpha_first
    k = min(max(k, 1), n)
    return alpha_first + (alpha_last - alpha_first) * (k - 1) / (n - 1)


def predicted_obstacle_positions(x, y, vx, vy, Ts, N, every=1):
    """Constant-velocity prediction (k, x_k, y_k) for k = every, 2*every, ..., N."""
    every = max(int(every), 1)
    return [(k, x + k * Ts * vx, y + k * Ts * vy) for k in range(every, N + 1, every)]


def status_text(mode_name, min_barrier, solve_time_s, success=True, fallback=None,
                num_active=0, num_obstacles=0, distance_to_goal=None, safety=None, note=None):
    """Multi-line text of the status panel next to the robot.

    safety: which safety mechanism acted (ControllerStatus.safety), shown unless 'none'; note: why
    the robot holds or stops (e.g. 'heading uncertain', 'operator stop'), shown on line 2."""
    if min_barrier is None or not math.isfinite(min_barrier):
        barrier = 'min h: none (no obstacles)'
    else:
        barrier = 'min h: %+.4f m^2' % min_barrier
    lines = ['mode: %s' % mode_name]
    if note:
        lines.append(note)
    if safety and safety != 'none':
        lines.append('safety: %s' % safety)
    lines += [barrier,
             'solve: %.1f ms%s' % (1000.0 * solve_time_s,
                                    '' if success else ' FAILED (%s)' % (fallback or 'fallback')),
             'active: %d / %d obstacles' % (num_active, num_obstacles)]
    if distance_to_goal is not None and math.isfinite(distance_to_goal):
        lines.append('to goal: %.2f m' % distance_to_goal)
    return '\n'.join(lines)


def safety_colours(safety):
    """(footprint colour name, status text colour name) for ControllerStatus.safety: the robot's
    footprint and its status panel turn red (``violated``) on an 'unsafe' step, when the applied
    command violates the barrier because nothing found satisfies it."""
    if safety == 'unsafe':
        return VIOLATED, VIOLATED
    return 'footprint', 'text'


def candidate_styles(candidates, chosen_label):
    """(label, colour name, line width [m]) per homotopy candidate (see StepResult.candidates):
    the applied one highlighted, infeasible ones in red, the others grey and thin."""
    styles = []
    for label, X, feasible, _ in candidates:
        if X is None:
            continue
        if label == chosen_label:
            styles.append((label, 'candidate_chosen', 0.03))
        else:
            styles.append((label, 'candidate_other' if feasible else 'candidate_infeasible', 0.012))
    return styles
