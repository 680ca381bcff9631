"""Unit tests of the ROS-free mission judge (mission_monitor's done / success rules)."""
import math

import pytest

from mecanum_nav.mission import MissionJudge
from mecanum_nav.reference import PathReference, SetpointReference


def setpoint_judge(**kw):
    args = dict(goal_tolerance_m=0.05, goal_tolerance_rad=0.1, time_limit_s=30.0, settle_s=0.5)
    args.update(kw)
    return MissionJudge(SetpointReference((2.0, 2.0, 0.0)), **args)


def test_reached_after_settling_inside_tolerance():
    judge = setpoint_judge()
    assert judge.update(10.0, (1.0, 1.0, 0.0)) is None
    assert judge.update(10.1, (1.97, 2.02, 0.05)) is None    # inside: settling starts
    assert judge.update(10.3, (1.99, 2.0, 0.0)) is None
    assert judge.update(10.6, (2.0, 2.0, 0.0)) == 'reached'
    verdict = judge.verdict()
    assert verdict['success'] and verdict['time_to_goal_s'] == pytest.approx(10.1)


def test_leaving_tolerance_restarts_settling_and_heading_counts():
    judge = setpoint_judge()
    judge.update(1.0, (2.0, 2.0, 0.0))
    judge.update(1.2, (2.1, 2.0, 0.0))                 # out again
    assert judge.update(1.6, (2.0, 2.0, 0.0)) is None  # settling restarted at 1.6
    assert judge.update(1.8, (2.0, 2.0, 0.3)) is None  # heading error 0.3 rad > 0.1
    assert judge.at_goal_since is None


def test_timeout_and_clearance_rules():
    judge = setpoint_judge(time_limit_s=5.0, d_safe=0.03, clearance_tolerance_m=0.02)
    judge.update(1.0, (0.0, 0.0, 0.0), clearances=[0.2, 0.005])
    assert judge.update(5.0, (0.0, 0.0, 0.0)) == 'timeout'
    verdict = judge.verdict()
    assert not verdict['success']
    assert verdict['min_clearance_m'] == pytest.approx(0.005)
    assert any('not reached' in r for r in verdict['reasons'])
    assert any('below d_safe' in r for r in verdict['reasons'])
    assert not verdict['collision']
    judge.update(6.0, (0, 0, 0), clearances=[-0.01])
    assert judge.verdict()['collision']


def test_trajectory_needs_the_reference_to_finish():
    square = PathReference.square((0.0, 0.0), 1.0, 0.5, heading='fixed')
    judge = MissionJudge(square, 0.05, 0.1, 60.0, settle_s=0.0)
    assert square.duration() == pytest.approx(8.0)
    start = square.final_pose()
    assert judge.update(0.5, start) is None           # at the final pose, but path not done
    assert judge.update(8.0, start) == 'reached'
    assert 'path progress' in judge.progress_line(4.0, (1.0, 1.0, 0.0))
    assert '50 %' in judge.progress_line(4.0, (1.0, 1.0, 0.0))
    assert math.isinf(setpoint_judge().min_clearance)
    assert 'distance to goal 2.83 m' in setpoint_judge().progress_line(0.0, (0, 0, 0))


def test_min_duration_keeps_a_mission_that_starts_at_its_goal_running():
    judge = setpoint_judge(min_duration_s=10.0)
    assert judge.update(0.0, (2.0, 2.0, 0.0)) is None
    assert judge.update(1.0, (2.0, 2.0, 0.0)) is None      # settled, but before 10 s
    assert judge.update(5.0, (2.0, 2.3, 0.0)) is None      # pushed away by an obstacle
    assert judge.update(9.8, (2.0, 2.01, 0.0)) is None     # back: settling restarts at 9.8
    assert judge.update(10.0, (2.0, 2.0, 0.0)) is None     # 0.2 s < settle_s
    assert judge.update(10.3, (2.0, 2.0, 0.0)) == 'reached'
    assert judge.verdict()['time_to_goal_s'] == pytest.approx(9.8)
