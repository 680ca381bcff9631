"""The arena shrinks by the robot's own position uncertainty (MpcController.step arena_margin,
Navigator.robot_inflation): the controller keeps the pose estimate that far inside, so the true
centre stays inside while the estimate is within k sigma of it. Real CasADi solves; the bounds
are the arena's by hand (x_max = 2.5 m)."""
import numpy as np
import pytest

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.model import step_kinematics
from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate
from mecanum_nav.offline.simulator import navigator_settings

SETTINGS = ControllerSettings(N=10, max_obstacles=2).validate()
X_MAX = SETTINGS.arena[1]


def settle_at_the_wall(controller, margin, steps=40):
    """Drive from 0.2 m inside the x_max wall towards a set-point on the wall itself; returns
    the largest x over the run and every plan."""
    state = np.array([X_MAX - 0.2, 1.0, 0.0])
    goal = np.array([X_MAX, 1.0, 0.0])
    largest = state[0]
    for _ in range(steps):
        result = controller.step(state, goal, [], arena_margin=margin)
        largest = max(largest, float(np.max(result.X[:, 0])))
        state = step_kinematics(state, result.u, SETTINGS.Ts)
    return largest, state


def test_the_step_keeps_the_robot_that_far_inside_the_arena():
    controller = MpcController(SETTINGS)
    largest, state = settle_at_the_wall(controller, 0.03)
    # soft arena rows (arena_slack_weight): within 1 mm of the shrunk bound, and up to it
    assert largest <= X_MAX - 0.03 + 1e-3
    assert state[0] == pytest.approx(X_MAX - 0.03, abs=5e-3)
    # the configured settings are untouched, and without a margin the wall itself is the bound
    assert controller.settings.arena == SETTINGS.arena
    controller.reset()
    largest, state = settle_at_the_wall(controller, 0.0)
    assert state[0] == pytest.approx(X_MAX, abs=5e-3) and largest <= X_MAX + 1e-3


def test_a_margin_is_capped_at_a_quarter_of_the_arena_and_validated():
    controller = MpcController(SETTINGS)
    state = np.array([1.0, 1.0, 0.0])
    # 3 m x 3 m arena: a 2 m margin is capped at 0.75 m, leaving x in [0.25, 1.75]
    result = controller.step(state, np.array([2.4, 1.0, 0.0]), [], arena_margin=2.0)
    assert np.all(result.X[:, 0] <= 1.75 + 1e-3)
    for bad in (-0.01, float('nan'), float('inf'), 'a', None):
        with pytest.raises(ValueError, match='arena_margin'):
            controller.step(state, state, [], arena_margin=bad)


def test_the_navigator_shrinks_the_arena_by_k_sigma_of_the_pose_estimate():
    # position std 0.01 m (covariance 1e-4 m^2 on both axes), robot_uncertainty_sigmas 2:
    # 0.02 m; cap max_robot_inflation_m 0.05 m
    controller = MpcController(SETTINGS)
    navigator = Navigator(controller, navigator_settings(path_layer={'enabled': False}))
    state = np.array([X_MAX - 0.2, 1.0, 0.0])
    navigator.step(0.0, PoseEstimate(0.0, state, (1e-4, 0.0, 0.0, 1e-4)),
                   ObstacleReport(0.0, 0.0, []))
    assert navigator.robot_inflation() == pytest.approx(0.02)
    navigator.submit_goal(0.0, (X_MAX - 0.01, 1.0, 0.0))
    now, largest = 0.1, state[0]
    for _ in range(40):
        command = navigator.step(now, PoseEstimate(now, state, (1e-4, 0.0, 0.0, 1e-4)),
                                 ObstacleReport(now, now, []))
        state = step_kinematics(state, command.twist, SETTINGS.Ts)
        largest = max(largest, state[0])
        now += SETTINGS.Ts
    assert largest <= X_MAX - 0.02 + 1e-3
    # a huge covariance is capped
    navigator.pose = PoseEstimate(now, state, (1.0, 0.0, 0.0, 1.0))
    assert navigator.robot_inflation() == pytest.approx(0.05)
    # no covariance (the ideal feed): no margin
    navigator.pose = PoseEstimate(now, state)
    assert navigator.robot_inflation() == 0.0
