"""Unit tests of the ROS-free marker decisions: barrier colours, footprint, fading, text."""
import math
import os
import re

import numpy as np
import pytest

from mecanum_nav import markers

RVIZ_CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', '..', 'rviz', 'mecanum_nav.rviz')


def test_barrier_state_rules():
    assert markers.barrier_state(0.5, active=False) == markers.INACTIVE
    assert markers.barrier_state(0.01, active=True) == markers.ACTIVE
    assert markers.barrier_state(-0.01, active=True) == markers.VIOLATED
    assert markers.barrier_state(0.5, active=True, slack_used=True) == markers.VIOLATED
    # tiny negative values from solver tolerance are not a violation
    assert markers.barrier_state(-1e-6, active=True) == markers.ACTIVE
    assert markers.barrier_state(float('inf'), active=False) == markers.INACTIVE


def test_barrier_states_per_obstacle_from_step_result_arrays():
    h = np.array([[0.3, 0.02, 0.4], [0.2, 0.01, -0.05], [0.1, 0.0, 0.2]])
    states = markers.barrier_states(h, active=[False, True, True], slack=np.zeros(3))
    assert states == [markers.INACTIVE, markers.ACTIVE, markers.VIOLATED]
    # slack per step and obstacle: obstacle 0 relaxed
    slack = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    states = markers.barrier_states(h[:, :2] + 1, active=[False, False], slack=slack[:, :2])
    assert states == [markers.VIOLATED, markers.INACTIVE]
    # scalar / unknown shape slack counts for all obstacles
    assert markers.barrier_states(h[:, :2] + 1, [False, False], slack=[0.2]) == \
        [markers.VIOLATED, markers.VIOLATED]
    assert markers.barrier_states(np.zeros((3, 0)), [], []) == []


def test_each_state_has_a_distinct_colour():
    colours = {markers.COLOURS[s] for s in (markers.INACTIVE, markers.ACTIVE, markers.VIOLATED)}
    assert len(colours) == 3


def test_safety_radius_is_sum():
    assert markers.safety_radius(0.1, 0.235, 0.03) == pytest.approx(0.365)


def test_footprint_corners_at_pose():
    points = markers.footprint_points(1.0, 2.0, 0.0)
    assert len(points) == 5 and points[0] == points[-1]
    assert points[0] == pytest.approx((1.17, 2.16))
    assert points[2] == pytest.approx((0.83, 1.84))
    # rotated by 90 degrees: the 340 mm side now lies along y
    points = markers.footprint_points(0.0, 0.0, math.pi / 2)
    assert points[0] == pytest.approx((-0.16, 0.17))
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    assert max(xs) - min(xs) == pytest.approx(0.32)
    assert max(ys) - min(ys) == pytest.approx(0.34)


def test_arena_rectangle_and_grow():
    assert markers.arena_points((-0.5, 2.5, -0.5, 2.5)) == \
        [(-0.5, -0.5), (2.5, -0.5), (2.5, 2.5), (-0.5, 2.5), (-0.5, -0.5)]
    assert markers.arena_points((0, 1, 0, 2), grow=0.5)[2] == (1.5, 2.5)


def test_circle_points_lie_on_circle():
    points = markers.circle_points(1.0, -1.0, 0.3, segments=12)
    assert len(points) == 13
    for x, y in points:
        assert math.hypot(x - 1.0, y + 1.0) == pytest.approx(0.3)


def test_prediction_fades_and_moves_at_constant_velocity():
    positions = markers.predicted_obstacle_positions(1.0, 1.0, 0.1, -0.2, 0.1, 20, every=5)
    assert [k for k, _, _ in positions] == [5, 10, 15, 20]
    assert positions[-1][1:] == pytest.approx((1.2, 0.6))
    alphas = [markers.fade_alpha(k, 20) for k in range(1, 21)]
    assert alphas[0] == pytest.approx(0.6) and alphas[-1] == pytest.approx(0.08)
    assert all(a > b for a, b in zip(alphas, alphas[1:]))


def test_status_text_content():
    text = markers.status_text('setpoint', 0.01234, 0.0123, num_active=1, num_obstacles=2,
                               distance_to_goal=1.5)
    assert 'mode: setpoint' in text and '+0.0123 m^2' in text and '12.3 ms' in text
    assert '1 / 2' in text and '1.50 m' in text
    text = markers.status_text('stopped', float('inf'), 0.002, success=False, fallback='stop')
    assert 'no obstacles' in text and 'FAILED (stop)' in text


def test_rviz_config_enables_every_marker_namespace():
    with open(RVIZ_CONFIG) as stream:
        config = stream.read()
    for namespace in markers.CONTROLLER_NAMESPACES + markers.TRACKER_NAMESPACES + \
            (markers.NS_GROUND_TRUTH,):
        assert re.search(r'^\s+%s: true$' % namespace, config, re.M), namespace


def test_raw_fix_drawn_only_when_coordinates_available():
    assert markers.usable_fix(1.0, 2.0, 0x02)
    assert not markers.usable_fix(1.0, 2.0, 0x03)      # bit 0: coordinates unavailable
    assert not markers.usable_fix(float('nan'), 2.0, 0x00)


def test_status_text_shows_hold_reason_and_safety_mechanism():
    text = markers.status_text('setpoint', 0.5, 0.01, safety='fallback-stop',
                               note='hold: heading uncertain')
    lines = text.split('\n')
    assert lines[:3] == ['mode: setpoint', 'hold: heading uncertain', 'safety: fallback-stop']
    assert 'safety' not in markers.status_text('idle', 0.5, 0.01, safety='none')


def test_candidate_styles_highlight_the_applied_one_and_skip_failed_solves():
    X = np.zeros((3, 3))
    candidates = [('left 7', X, True, 5.0), ('right 7', X, True, 4.0), ('wait 7', X, False, 9.0),
                  ('failed', None, False, float('inf'))]
    styles = markers.candidate_styles(candidates, 'right 7')
    assert styles == [('left 7', 'candidate_other', 0.012), ('right 7', 'candidate_chosen', 0.03),
                      ('wait 7', 'candidate_infeasible', 0.012)]
    assert markers.NS_CANDIDATES in markers.CONTROLLER_NAMESPACES
    assert markers.NS_CANDIDATES in markers.CONDITIONAL_NAMESPACES
