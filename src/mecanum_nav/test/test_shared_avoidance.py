"""Shared avoidance for fleets (issue 20, part 4; navigation.shared_avoidance): plans, the
constant-velocity fit of a plan, the reciprocal share, the staleness and membership fallbacks,
the head-on tie-break, validation, and the navigator's plan exchange; hand-computed numbers
throughout (closed loops: test_fleet.py)."""
import math

import numpy as np
import pytest

from mecanum_nav.navigation.shared_avoidance import (RobotPlan, SharedAvoidanceSettings,
                                                     effective_share, fit_constant_velocity,
                                                     is_fresh, shared_row, shared_rows,
                                                     tie_break_offset)
from mecanum_nav.obstacles import ObstacleState

R, D_SAFE, TS = 0.235, 0.03, 0.1


@pytest.fixture(scope='module')
def controller():
    from mecanum_nav.controller.mpc import MpcController
    from mecanum_nav.controller.settings import ControllerSettings
    return MpcController(ControllerSettings(N=10, max_obstacles=3))


def straight_plan(address, start, velocity, stamp, points=4, radius=R):
    """A plan along a straight line: ``points`` positions start + velocity m Ts from ``stamp``."""
    m = np.arange(points)[:, None]
    return RobotPlan(address=address, stamp=stamp, period_s=TS, radius=radius,
                     positions=np.asarray(start, dtype=float) + TS * m * np.asarray(velocity))


def robot(address, x, y):
    return ObstacleState(x=x, y=y, vx=0.0, vy=0.0, radius=R, id=address, is_static=False,
                         velocity_std=0.3)


def test_a_plan_is_interpolated_between_its_points_and_extrapolated_along_its_last_segment():
    plan = RobotPlan(address=2, stamp=10.0, period_s=0.5, radius=R,
                     positions=[(0.0, 0.0), (1.0, 0.0), (2.0, 1.0)])
    got = plan.positions_at([9.0, 10.25, 10.75, 11.0, 11.5])
    # before the stamp: the first point; halfway along each segment; 1 s past the last point's
    # time (u = 3): (1, 0) + 2 x (1, 1)
    np.testing.assert_allclose(got, [[0, 0], [0.5, 0], [1.5, 0.5], [2, 1], [3, 2]], atol=1e-12)
    assert plan.age(10.3) == pytest.approx(0.3)


@pytest.mark.parametrize('fields,message', [
    (dict(positions=[(0.0, 0.0)]), r'positions: expected \(n >= 2, 2\)'),
    (dict(positions=[(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)]), r'positions: expected'),
    (dict(positions=[(0.0, 0.0), (math.nan, 0.0)]), 'positions: every position must be finite'),
    (dict(period_s=0.0), r'period_s: expected a finite number > 0, got 0.0'),
    (dict(radius=-0.1), r'radius: expected a finite number > 0'),
    (dict(stamp=math.inf), r'stamp: expected a finite number, got inf'),
])
def test_a_malformed_plan_is_refused_with_the_field(fields, message):
    values = dict(address=1, stamp=0.0, period_s=0.1, radius=R,
                  positions=[(0.0, 0.0), (0.1, 0.0)])
    values.update(fields)
    with pytest.raises(ValueError, match=message):
        RobotPlan(**values)


@pytest.mark.parametrize('name,value', [('share', 0.0), ('share', 1.5), ('plan_timeout_s', 0.0),
                                        ('plan_age_growth_m_s', -0.1),
                                        ('tie_break_angle_rad', 2.0),
                                        ('tie_break_offset_m', math.nan), ('share', True),
                                        ('reciprocal_min_speed_m_s', -0.01)])
def test_bad_shared_avoidance_settings_are_refused(name, value):
    with pytest.raises(ValueError, match='shared avoidance %s: expected a number in' % name):
        SharedAvoidanceSettings(**{name: value})


def test_the_constant_velocity_fit_by_hand():
    # points on a line through the anchor: exact, no residual
    v, residual = fit_constant_velocity([1.0, 2.0], [(1.0, 2.0), (2.0, 4.0)], (0.0, 0.0))
    assert v.tolist() == pytest.approx([1.0, 2.0]) and residual == pytest.approx(0.0)
    # a robot that moved 1 m in the first second and then stood: v = (1 + 2) / (1 + 4) = 0.6;
    # residuals |1 - 0.6| / 1 = 0.4 and |1 - 1.2| / 2 = 0.1 per second of lead time
    v, residual = fit_constant_velocity([1.0, 2.0], [(1.0, 0.0), (1.0, 0.0)], (0.0, 0.0))
    assert v.tolist() == pytest.approx([0.6, 0.0]) and residual == pytest.approx(0.4)
    with pytest.raises(ValueError, match='lead times must be > 0'):
        fit_constant_velocity([0.0], [(1.0, 0.0)], (0.0, 0.0))


def test_the_share_is_at_least_what_the_row_can_express():
    # (R_i + d_safe) / (R_i + R_j + d_safe) = 0.265 / 0.5 = 0.53 for two paper robots
    assert effective_share(0.5, R, R, D_SAFE) == pytest.approx(0.53)
    assert effective_share(0.8, R, R, D_SAFE) == pytest.approx(0.8)
    # a small other robot: 0.265 / 0.365
    assert effective_share(0.5, R, 0.1, D_SAFE) == pytest.approx(0.265 / 0.365)


def test_a_head_on_pair_shares_the_barrier_and_both_pass_right():
    """Robot A at (0, 0) driving +x at 0.2 m/s, robot B at (2, 0) driving -x; both plans one
    period old. Share 0.53: A's row of B is q = 0.47 P_A + 0.53 P_B, at now (1.06, 0), moving
    at 0.47 x 0.2 - 0.53 x 0.2 = -0.012 m/s along x, radius 0.53 x 0.5 - 0.265 = 0 plus the
    age growth 0.53 x 0.2 m/s x 0.1 s = 0.0106 m; exactly head-on, so the tie-break moves it
    0.05 m to A's left (+y). B's row of A mirrors it: (0.94, -0.05), so A passes below the
    meeting point and B above it: each passes the other on its right."""
    settings = SharedAvoidanceSettings()
    now = 5.0
    plan_a = straight_plan(1, (-0.02, 0.0), (0.2, 0.0), now - TS)
    plan_b = straight_plan(2, (2.02, 0.0), (-0.2, 0.0), now - TS)
    row = shared_row(robot(2, 2.0, 0.0), plan_a, plan_b, (0.0, 0.0), now, 2, TS, R, D_SAFE, 0.0,
                     settings)
    assert (row.x, row.y) == pytest.approx((1.06, 0.05))
    assert (row.vx, row.vy) == pytest.approx((-0.012, 0.0))
    assert row.radius == pytest.approx(0.0106)
    assert row.velocity_std == pytest.approx(0.0, abs=1e-12)   # a straight plan fits exactly
    assert row.id == 2 and not row.is_static
    mirror = shared_row(robot(1, 0.0, 0.0), plan_b, plan_a, (2.0, 0.0), now, 2, TS, R, D_SAFE,
                        0.0, settings)
    assert (mirror.x, mirror.y) == pytest.approx((0.94, -0.05))
    # the robot's own position uncertainty adds to the radius, as for any obstacle
    inflated = shared_row(robot(2, 2.0, 0.0), plan_a, plan_b, (0.0, 0.0), now, 2, TS, R, D_SAFE,
                          0.04, settings)
    assert inflated.radius == pytest.approx(0.0506)


def test_full_responsibility_against_the_plan_at_share_one():
    """Share 1: the row is the other robot's plan itself (centre, velocity), full radius
    R_i + R_j + d_safe - (R_i + d_safe) = R_j; no tie-break here (offset 0)."""
    settings = SharedAvoidanceSettings(share=1.0, tie_break_offset_m=0.0, plan_age_growth_m_s=0.0)
    plan_a = straight_plan(1, (0.0, 0.0), (0.0, 0.0), 1.0)
    plan_b = straight_plan(2, (1.0, 1.0), (0.0, -0.1), 1.0)
    row = shared_row(robot(2, 0.9, 1.1), plan_a, plan_b, (0.0, 0.0), 1.0, 3, TS, R, D_SAFE, 0.0,
                     settings)
    assert (row.x, row.y, row.vx, row.vy, row.radius) == pytest.approx((1.0, 1.0, 0.0, -0.1, R))


def test_a_robot_planning_to_stand_is_avoided_with_full_responsibility():
    """reciprocal_min_speed_m_s 0.05: the other robot's plan stands still (holding at its goal),
    so no share: the row is its plan at (1, 0), still, with radius 0.5 - 0.265 = R_j plus the
    age growth 1 x 0.2 m/s x 0.1 s = 0.02 m. Planning 0.1 m/s it gets the share 0.53 again."""
    settings = SharedAvoidanceSettings(reciprocal_min_speed_m_s=0.05, tie_break_offset_m=0.0)
    now = 2.0
    own = straight_plan(1, (-0.01, 0.0), (0.1, 0.0), now - TS)
    standing = straight_plan(2, (1.0, 0.0), (0.0, 0.0), now - TS)
    row = shared_row(robot(2, 1.0, 0.0), own, standing, (0.0, 0.0), now, 2, TS, R, D_SAFE, 0.0,
                     settings)
    assert (row.x, row.y, row.vx, row.vy) == pytest.approx((1.0, 0.0, 0.0, 0.0))
    assert row.radius == pytest.approx(R + 0.02)
    moving = straight_plan(2, (1.0, 0.0), (0.0, 0.1), now - TS)   # at (1, 0.01) now
    row = shared_row(robot(2, 1.0, 0.0), own, moving, (0.0, 0.0), now, 2, TS, R, D_SAFE, 0.0,
                     settings)
    # q(0) = 0.47 (0, 0) + 0.53 (1, 0.01); radius 0 + 0.53 x 0.2 x 0.1
    assert (row.x, row.y) == pytest.approx((0.53, 0.0053))
    assert row.radius == pytest.approx(0.0106)


def test_the_residual_growth_covers_every_planned_point():
    """A plan that stops halfway: the fitted disc, grown by velocity_std per second of lead
    time, still contains every point of q(k)."""
    settings = SharedAvoidanceSettings(tie_break_offset_m=0.0)
    own = straight_plan(1, (0.0, 0.0), (0.0, 0.0), 0.0, points=12)
    positions = np.array([(2.0 - min(m, 5) * 0.02, 0.5) for m in range(12)])
    other = RobotPlan(address=2, stamp=0.0, period_s=TS, radius=R, positions=positions)
    row = shared_row(robot(2, 2.0, 0.5), own, other, (0.0, 0.0), 0.0, 10, TS, R, D_SAFE, 0.0,
                     settings)
    s = 0.53
    assert row.velocity_std > 0.0
    for k in range(1, 11):
        q = s * positions[k]
        centre = np.array([row.x + row.vx * k * TS, row.y + row.vy * k * TS])
        assert np.hypot(*(q - centre)) <= row.velocity_std * k * TS + 1e-12


def test_the_tie_break_ramps_from_head_on_to_its_angle():
    settings = SharedAvoidanceSettings(tie_break_offset_m=0.05, tie_break_angle_rad=0.35)
    d = (1.0, 0.0)   # the other robot 1 m ahead along x, both at 0.2 m/s

    def at(own_angle, other_angle=0.0, speed=0.2):   # each velocity's angle off head-on
        own = (speed * math.cos(own_angle), speed * math.sin(own_angle))
        other = (-speed * math.cos(other_angle), speed * math.sin(other_angle))
        return tie_break_offset(d, own, other, settings)

    assert at(0.0) == pytest.approx(0.05)
    # halfway in cos: cos a = (1 + cos 0.35) / 2 -> half the offset; the larger angle counts
    half = math.acos((1.0 + math.cos(0.35)) / 2.0)
    assert at(half) == pytest.approx(0.025) and at(0.1, half) == pytest.approx(0.025)
    assert at(0.35) == pytest.approx(0.0, abs=1e-12) and at(0.5) == 0.0
    # a right-angle crossing on a collision course is not symmetric: the other robot comes in
    # from 45 deg off the robot's heading; no tie-break
    assert tie_break_offset((1.0, -1.0), (0.2, 0.0), (0.0, 0.2), settings) == 0.0
    assert at(0.0, speed=0.04) == 0.0           # below TIE_BREAK_MIN_SPEED_M_S: not moving
    assert tie_break_offset(d, (0.2, 0.0), (0.0, 0.0), settings) == 0.0   # the other stands
    assert tie_break_offset(d, (-0.2, 0.0), (0.2, 0.0), settings) == 0.0  # moving apart


def test_stale_plans_non_members_statics_and_the_ablation_keep_full_responsibility():
    settings = SharedAvoidanceSettings()
    now = 3.0
    own = straight_plan(1, (0.0, 0.0), (0.1, 0.0), now - TS)
    fresh = straight_plan(2, (1.5, 0.0), (-0.1, 0.0), now - 0.3)     # exactly at the timeout
    stale = straight_plan(3, (0.0, 1.5), (0.0, -0.1), now - 0.31)    # 10 ms past it
    post = ObstacleState(x=1.0, y=1.0, radius=0.1, id=2, is_static=True)   # a static with id 2
    person = robot(11, 0.5, -1.0)                                    # not a fleet member
    obstacles = [robot(2, 1.5, 0.0), robot(3, 0.0, 1.5), post, person]
    plans = {2: fresh, 3: stale}
    assert is_fresh(fresh, now, settings) and not is_fresh(stale, now, settings)
    assert not is_fresh(fresh, now - 0.61, settings)   # stamped 0.31 s in the future
    out = shared_rows(obstacles, plans, own, (0.0, 0.0), now, 3, TS, R, D_SAFE, 0.0, settings)
    assert out[0] is not obstacles[0] and out[0].radius < R
    assert out[1:] == obstacles[1:] and all(a is b for a, b in zip(out[1:], obstacles[1:]))
    # no plan of its own yet, or the ablation: every obstacle as reported
    for own_plan, enabled in ((None, True), (own, False)):
        off = SharedAvoidanceSettings(enabled=enabled)
        assert all(a is b for a, b in zip(
            shared_rows(obstacles, plans, own_plan, (0.0, 0.0), now, 3, TS, R, D_SAFE, 0.0, off),
            obstacles))


def test_the_navigator_publishes_its_plan_and_takes_the_others(controller):
    """A real navigator and controller: after a step that ran the controller ``plan`` is the
    applied prediction with the step's stamp and the robot's address and radius; a plan of
    another robot is taken (its own and older ones ignored), and that robot's controller slot
    becomes the shared row while the plan is fresh, the tracker's obstacle once it is stale."""
    from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate
    from mecanum_nav.offline.simulator import navigator_settings
    navigator = Navigator(controller, navigator_settings(path_layer={'enabled': False}),
                          address=1)
    navigator.submit_goal(0.0, (1.5, 1.0, 0.0))
    s = navigator.settings
    other = robot(2, 2.2, 1.0)
    pose = PoseEstimate(0.0, np.array([0.5, 1.0, 0.0]))
    command = navigator.step(0.0, pose, ObstacleReport(0.0, 0.0, [other]))
    assert command.controller_ran and navigator.shared_slots == 0   # no plans yet
    plan = navigator.plan
    assert plan.address == 1 and plan.stamp == 0.0 and plan.radius == s.robot_radius
    assert plan.positions.shape == (s.N + 1, 2)
    np.testing.assert_allclose(plan.positions, command.result.X[:, :2], atol=1e-12)
    theirs = straight_plan(2, (2.2, 1.0), (-0.1, 0.0), 0.0, points=s.N + 1)
    assert not navigator.receive_plan(straight_plan(1, (0, 0), (0, 0), 0.0))   # its own address
    assert navigator.receive_plan(theirs)
    assert not navigator.receive_plan(straight_plan(2, (0, 0), (0, 0), -1.0))  # older
    command = navigator.step(s.Ts, PoseEstimate(s.Ts, np.array([0.5, 1.0, 0.0])),
                             ObstacleReport(s.Ts, s.Ts, [other]))
    assert navigator.shared_slots == 1 and navigator.counts['shared_rows'] == 1
    slot = command.controller_obstacles[0]
    assert slot.id == 2 and slot.x < other.x and slot.radius < other.radius
    # 0.4 s later the plan is stale (> 0.3 s): the tracker's obstacle again
    command = navigator.step(0.4, PoseEstimate(0.4, np.array([0.5, 1.0, 0.0])),
                             ObstacleReport(0.4, 0.4, [other]))
    assert navigator.shared_slots == 0 and command.controller_obstacles[0] is other
