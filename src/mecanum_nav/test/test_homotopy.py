"""Unit tests of the homotopy-candidate geometry: sides, closest approach, warm starts, the choice
with hysteresis. Hand-made encounters along the x axis, so the expectations follow by hand."""
import math

import numpy as np
import pytest

from mecanum_nav import homotopy as H
from mecanum_nav.model import rollout

Ts, N, V_MAX, OMEGA_MAX = 0.1, 20, 0.26, 1.8


def straight_plan(y=0.0, speed=0.2):
    """Plan from (0, y) along +x at ``speed``."""
    k = np.arange(N + 1)
    return np.column_stack([k * Ts * speed, np.full(N + 1, y), np.zeros(N + 1)])


def goal_ref(x=2.0, y=0.0, theta=0.0):
    return np.tile([x, y, theta], (N + 1, 1))


def test_travel_direction_points_at_the_reference_end():
    np.testing.assert_allclose(H.travel_direction([0, 0, 0], goal_ref(3, 4)), [0.6, 0.8])


def test_parked_robot_travel_direction_is_its_heading():
    d = H.travel_direction([1.0, 1.0, math.pi / 2], goal_ref(1.0, 1.0))
    np.testing.assert_allclose(d, [0.0, 1.0], atol=1e-12)


def test_closest_approach_of_head_on_encounter():
    # Robot at 0.2 m/s from x=0, obstacle from x=1.2 at -0.4 m/s: they meet when
    # 0.02 k = 1.2 - 0.04 k, k = 20, both at x = 0.4.
    row = np.array([1.2, 0.0, -0.4, 0.0, 0.1])
    k, dist = H.closest_approach(straight_plan(), row, Ts)
    assert k == 20 and dist == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('y, expected', [(0.3, H.LEFT), (-0.3, H.RIGHT), (0.01, H.WAIT)])
def test_side_of_static_obstacle(y, expected):
    row = np.array([1.0, 0.0, 0.0, 0.0, 0.1])
    plan = straight_plan(y=y, speed=0.26)   # passes x = 1.0 at step ~4
    assert H.side_of(plan, row, Ts, np.array([1.0, 0.0])) == expected


def test_side_is_relative_to_travel_direction():
    row = np.array([-1.0, 0.0, 0.0, 0.0, 0.1])
    plan = straight_plan(y=0.3, speed=-0.26)  # travelling -x, above the obstacle: its right side
    assert H.side_of(plan, row, Ts, np.array([-1.0, 0.0])) == H.RIGHT


def test_threatening_obstacles_nearest_first_within_trigger():
    rows = np.array([[1.0, 0.9, 0, 0, 0.1],     # 0.9 - 0.1 = 0.8 m from the plan
                     [0.5, 0.3, 0, 0, 0.1],     # 0.3 - 0.1 = 0.2 m
                     [3.0, 3.0, 0, 0, 0.1]])    # far
    plan = straight_plan(speed=0.26)
    assert H.threatening_obstacles(plan, rows, Ts, 1.0, limit=3) == [1, 0]
    assert H.threatening_obstacles(plan, rows, Ts, 0.5, limit=3) == [1]
    assert H.threatening_obstacles(plan, rows, Ts, 1.0, limit=1) == [1]
    assert H.threatening_obstacles(plan, np.zeros((0, 6)), Ts, 1.0, limit=3) == []


@pytest.mark.parametrize('side', [H.LEFT, H.RIGHT])
def test_detour_guess_passes_on_the_asked_side_with_clearance(side):
    state = np.array([0.0, 0.0, 0.0])
    ref = goal_ref(2.0, 0.0)
    row = np.array([1.0, 0.0, 0.0, 0.0, 0.1])
    U = H.detour_guess(state, ref, row, side, clearance_m=0.45, Ts=Ts, v_max=V_MAX,
                       omega_max=OMEGA_MAX)
    assert U.shape == (N, 3)
    assert np.all(np.abs(U[:, :2]) <= V_MAX + 1e-12) and np.all(np.abs(U[:, 2]) <= OMEGA_MAX)
    X = rollout(state, U, Ts)
    assert H.side_of(X, row, Ts, np.array([1.0, 0.0])) == side
    # It heads for the waypoint (1.0, +-0.45) at full speed: 0.26 m/s for 2 s covers 0.52 m of
    # the 1.095 m to it, all of it lateral-and-forward in the right proportion.
    assert np.sign(X[-1, 1]) == side
    assert X[-1, 1] * side == pytest.approx(0.52 * 0.45 / math.hypot(1.0, 0.45), abs=0.02)


def test_detour_around_moving_obstacle_aims_at_its_predicted_position():
    state = np.array([0.0, 0.0, 0.0])
    ref = goal_ref(2.0, 0.0)
    row = np.array([2.0, 0.0, -0.5, 0.0, 0.1])   # head-on, meets the straight line early
    U = H.detour_guess(state, ref, row, H.LEFT, 0.45, Ts, V_MAX, OMEGA_MAX)
    X = rollout(state, U, Ts)
    assert H.side_of(X, row, Ts, np.array([1.0, 0.0])) == H.LEFT


def test_wait_guess_backs_away_from_a_close_obstacle_and_else_stands():
    state = np.array([0.0, 0.0, 0.0])
    near = np.array([[0.4, 0.0, -0.3, 0.0, 0.1]])
    U = H.wait_guess(state, goal_ref(), near, Ts, V_MAX, OMEGA_MAX, clearance_m=0.5)
    assert U[0, 0] == pytest.approx(-V_MAX) and U[0, 1] == pytest.approx(0.0, abs=1e-12)
    far = np.array([[2.0, 0.0, 0.0, 0.0, 0.1]])
    assert not np.any(H.wait_guess(state, goal_ref(), far, Ts, V_MAX, OMEGA_MAX, 0.5))


def test_choose_cheapest_feasible():
    c = [H.Candidate('left 1', True, 5.0), H.Candidate('right 1', True, 4.0),
         H.Candidate('wait', False, 1.0)]
    assert H.choose(c, None, 0.2).label == 'right 1'


L1, R1 = ((1, H.LEFT),), ((1, H.RIGHT),)


def test_choose_keeps_previous_side_within_hysteresis():
    c = [H.Candidate('left 1', True, 4.5, None, L1), H.Candidate('right 1', True, 4.0, None, R1)]
    assert H.choose(c, L1, 0.2).label == 'left 1'      # 4.5 <= 1.2 * 4.0
    assert H.choose(c, L1, 0.1).label == 'right 1'     # 4.5 > 1.1 * 4.0


def test_choose_never_keeps_an_infeasible_previous():
    c = [H.Candidate('left 1', False, 1.0, None, L1), H.Candidate('right 1', True, 4.0, None, R1)]
    assert H.choose(c, L1, 10.0).label == 'right 1'


def test_choose_keep_first_keeps_the_warm_started_plan_while_it_is_feasible():
    # after an escape: the first candidate (warm-started from the escape) twice the cost of the
    # other side is kept; once infeasible, the usual rule picks the feasible other side
    c = [H.Candidate('right 1', True, 8.0, None, R1), H.Candidate('left 1', True, 4.0, None, L1)]
    assert H.choose(c, L1, 0.2, keep_first=True).label == 'right 1'
    assert H.choose(c, L1, 0.2).label == 'left 1'
    c[0].feasible = False
    assert H.choose(c, R1, 0.2, keep_first=True).label == 'left 1'


def test_choose_keeps_the_topology_when_the_nearest_obstacle_changes():
    # The applied plan passed 1 on the left; now 2 is nearer: the same plan (left of 1, right of
    # 2) is the previous topology still, an alternative passing 1 on the right is not.
    previous = ((1, H.LEFT),)
    same = H.Candidate('right 2, left 1', True, 4.6, None, ((1, H.LEFT), (2, H.RIGHT)))
    other = H.Candidate('right 1, right 2', True, 4.0, None, ((1, H.RIGHT), (2, H.RIGHT)))
    assert H.choose([same, other], previous, 0.2) is same     # 4.6 <= 4.8
    assert H.choose([same, other], previous, 0.1) is other    # 4.6 > 4.4


def test_same_topology_waiting_agrees_with_either_side_and_unknown_obstacles_do_not_count():
    assert H.same_topology(((1, H.LEFT),), ((1, H.WAIT),))
    assert H.same_topology(((1, H.LEFT), (2, H.RIGHT)), ((1, H.LEFT), (3, H.LEFT)))
    assert not H.same_topology(((1, H.LEFT), (2, H.RIGHT)), ((2, H.LEFT),))
    assert not H.same_topology(None, ((1, H.LEFT),))
    assert H.topology_label(((1, H.LEFT), (12, H.WAIT))) == 'left 1, wait 12'


def test_topology_of_leaves_out_obstacles_the_plan_does_not_pass_closely():
    # The plan along y = 1.2 past obstacles (radius 0.1) at (1, 1) and (1, 0.3): reach 0.265 m,
    # the first's safety circle is 0.2 - 0.365 < 0.3 m away (passed, on its left), the second's
    # 0.9 - 0.365 = 0.535 m > 0.3 m (no side of it).
    X = np.column_stack([np.linspace(0.0, 2.0, 21), np.full(21, 1.2), np.zeros(21)])
    rows = np.array([[1.0, 1.0, 0.0, 0.0, 0.1], [1.0, 0.3, 0.0, 0.0, 0.1]])
    direction = np.array([1.0, 0.0])
    assert H.topology_of(X, rows, [0, 1], [7, 8], 0.1, direction) == ((7, H.LEFT), (8, H.LEFT))
    assert H.topology_of(X, rows, [0, 1], [7, 8], 0.1, direction, reach_m=0.265) == \
        ((7, H.LEFT),)


def test_topology_of_keeps_a_side_through_the_undecided_band():
    # The robot drives along y = 1.01 past an obstacle standing at (1, 1): 1 cm to its left,
    # inside the 2 cm band, so undecided on its own, and left if it was left before.
    X = np.column_stack([np.linspace(0.0, 2.0, 21), np.full(21, 1.01), np.zeros(21)])
    rows = np.array([[1.0, 1.0, 0.0, 0.0, 0.1]])
    direction = np.array([1.0, 0.0])
    assert H.topology_of(X, rows, [0], [7], 0.1, direction) == ((7, H.WAIT),)
    assert H.topology_of(X, rows, [0], [7], 0.1, direction, ((7, H.RIGHT),)) == ((7, H.RIGHT),)
    X[:, 1] = 1.2   # 20 cm to the left: left, whatever it was
    assert H.topology_of(X, rows, [0], [7], 0.1, direction, ((7, H.RIGHT),)) == ((7, H.LEFT),)


def test_choose_without_feasible_takes_cheapest_and_needs_candidates():
    c = [H.Candidate('a', False, 3.0), H.Candidate('b', False, 2.0)]
    assert H.choose(c, None, 0.2).label == 'b'
    with pytest.raises(ValueError):
        H.choose([], None, 0.2)


def test_candidate_topologies_symmetric_plan_gets_both_sides_then_wait():
    rows = np.array([[1.0, 0.0, -0.2, 0.0, 0.1]])
    plan = straight_plan(speed=0.0)          # braking on the line: undecided
    d = np.array([1.0, 0.0])
    assert H.candidate_topologies(plan, rows, Ts, d, 1.5, 4) == [(H.LEFT, 0), (H.RIGHT, 0),
                                                                  (H.WAIT, None)]
    assert H.candidate_topologies(plan, rows, Ts, d, 1.5, 2) == [(H.LEFT, 0)]
    assert H.candidate_topologies(plan, rows, Ts, d, 1.5, 1) == []


def test_candidate_topologies_decided_plan_gets_the_other_side():
    rows = np.array([[1.0, 0.0, 0.0, 0.0, 0.1]])
    plan = straight_plan(y=0.3, speed=0.26)
    d = np.array([1.0, 0.0])
    assert H.candidate_topologies(plan, rows, Ts, d, 1.5, 3) == [(H.RIGHT, 0), (H.WAIT, None)]
    assert H.candidate_topologies(plan, np.zeros((0, 6)), Ts, d, 1.5, 3) == []


def test_an_obstacle_already_passed_is_no_encounter():
    # The robot at x = 1.0 moving +x, the obstacle 0.4 m behind it moving -x: closest now and
    # separating.
    plan = straight_plan(speed=0.2) + np.array([1.0, 0.0, 0.0])
    behind = np.array([[0.6, 0.0, -0.1, 0.0, 0.1]])
    assert H.threatening_obstacles(plan, behind, Ts, 1.0, limit=3) == []
    ahead = np.array([[1.4, 0.0, -0.1, 0.0, 0.1]])
    assert H.threatening_obstacles(plan, ahead, Ts, 1.0, limit=3) == [0]


# -- committed sides (the topology switch count) ----------------------------------------------

def _line(start, end, n=N + 1):
    return np.column_stack([np.linspace(start[0], end[0], n), np.linspace(start[1], end[1], n),
                            np.zeros(n)])


def test_swept_angle_of_a_pass_and_its_side():
    # Along y = 0.3 from x = 0 to 2 past a post at (1, 0): the bearing from the post turns from
    # atan2(0.3, -1) to atan2(0.3, 1), clockwise by pi - 2 atan(0.3): passed on its left.
    row = np.array([1.0, 0.0, 0.0, 0.0, 0.1])
    X = _line((0.0, 0.3), (2.0, 0.3))
    assert H.swept_angle(X, row, Ts) == pytest.approx(-(math.pi - 2.0 * math.atan(0.3)))
    assert H.committed_side(X, row, Ts) == H.LEFT == H.side_of(X, row, Ts, np.array([1.0, 0.0]))
    assert H.committed_side(_line((0.0, -0.3), (2.0, -0.3)), row, Ts) == H.RIGHT
    # A walker coming the other way at 0.5 m/s from x = 0.5 to -0.5 in the 2 s, the robot
    # parked at (0, 0.3): relative to the walker the robot passes it on its left (the robot to
    # the left along the relative motion, +x), by pi - 2 atan(0.3 / 0.5).
    walker = np.array([0.5, 0.0, -0.5, 0.0, 0.1])
    parked = _line((0.0, 0.3), (0.0, 0.3))
    assert H.swept_angle(parked, walker, Ts) == pytest.approx(-(math.pi
                                                                - 2.0 * math.atan(0.3 / 0.5)))
    assert H.committed_side(parked, walker, Ts) == H.LEFT


def test_a_plan_that_ends_before_the_encounter_has_no_committed_side():
    # A 0.4 m plan toward a post 0.7 m ahead, 5 cm to the left of the line, ending 0.3 m short
    # of it (within reach of its safety circle): side_of calls it RIGHT (beyond the 2 cm band),
    # but the bearing turns by atan(0.05 / 0.3) - atan(0.05 / 0.7) = 0.094 rad < pi / 4: no
    # side; the committed topology keeps the one from before.
    row = np.array([0.7, 0.05, 0.0, 0.0, 0.1])
    X = _line((0.0, 0.0), (0.4, 0.0))
    d = np.array([1.0, 0.0])
    assert H.side_of(X, row, Ts, d) == H.RIGHT
    assert abs(H.swept_angle(X, row, Ts)) == pytest.approx(math.atan(0.05 / 0.3)
                                                           - math.atan(0.05 / 0.7))
    assert H.committed_side(X, row, Ts) == H.WAIT
    rows = row[None, :]
    assert H.topology_of(X, rows, [0], [7], Ts, d, ((7, H.LEFT),), reach_m=0.265,
                         commit_rad=H.COMMIT_ANGLE_RAD) == ((7, H.LEFT),)
    assert H.topology_of(X, rows, [0], [7], Ts, d, ((7, H.LEFT),)) == ((7, H.RIGHT),)


def test_creeping_beside_a_parked_mover_has_no_committed_side():
    # The robot stands 0.3 m beside a parked mover at the origin and creeps 1 cm forward, then 1
    # cm back: side_of follows the relative motion and flips (LEFT, then RIGHT); the bearing
    # turns by atan(0.01 / 0.3) = 0.033 rad either way: no side either time.
    row = np.array([0.0, 0.0, 0.0, 0.0, 0.1])
    d = np.array([1.0, 0.0])
    forward, back = _line((0.0, 0.3), (0.01, 0.3)), _line((0.01, 0.3), (0.0, 0.3))
    assert H.side_of(forward, row, Ts, d) == H.LEFT and H.side_of(back, row, Ts, d) == H.RIGHT
    for X in (forward, back):
        assert abs(H.swept_angle(X, row, Ts)) == pytest.approx(math.atan(0.01 / 0.3))
        assert H.topology_of(X, row[None, :], [0], [7], Ts, d, ((7, H.LEFT),), reach_m=0.265,
                             commit_rad=H.COMMIT_ANGLE_RAD) == ((7, H.LEFT),)
