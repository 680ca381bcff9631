"""Executed = certified in the navigator (issue 18 part 5): what the base executes
(``base_executes``, the real mecanum_base functions) reaches the controller as the previous input of
its wheel-speed rate rows, offline as on the robot; the operator stop decelerates at the base's
limit. Shipped numbers: r = 0.04 m, 60 rad/s^2, base ticks at 50 Hz, Ts = 0.1 s: one tick passes a
wheel change of 1.2 rad/s, one control period 6 rad/s."""
import numpy as np
import pytest

from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.model import step_kinematics
from mecanum_nav.navigation.navigator import (Navigator, ObstacleReport, PoseEstimate,
                                              base_executes)
from mecanum_nav.offline.simulator import navigator_settings

TS = 0.1


@pytest.fixture(scope='module')
def settings():
    return ControllerSettings(N=10, max_obstacles=2, max_wheel_accel=60.0, base_rate_hz=50.0,
                              wheel_radius=0.04, half_wheelbase=0.115, half_track=0.135,
                              max_wheel_speed=20.0).validate()


def test_base_executes_hand_computed(settings):
    # 0.04 m/s forward: 1 rad/s on every wheel, within one tick (1.2): unchanged.
    twist, changed = base_executes(settings, np.zeros(3), [0.04, 0.0, 0.0], TS)
    np.testing.assert_allclose(twist, [0.04, 0.0, 0.0], atol=1e-15)
    assert not changed
    # 0.2 m/s: 5 rad/s > 1.2 in the first tick (ramped), reached within the period (6 rad/s).
    twist, changed = base_executes(settings, np.zeros(3), [0.2, 0.0, 0.0], TS)
    np.testing.assert_allclose(twist, [0.2, 0.0, 0.0], atol=1e-15)
    assert changed
    # Diagonal (0.26, 0.26, 0) to zero: FR and RL at 13 rad/s, FL and RR at 0; one period
    # removes 6 rad/s along the straight line: 7/13 of the twist is left.
    twist, changed = base_executes(settings, [0.26, 0.26, 0.0], np.zeros(3), TS)
    np.testing.assert_allclose(twist, np.array([0.26, 0.26, 0.0]) * 7.0 / 13.0, atol=1e-15)
    assert changed
    # 1 m/s forward needs 25 rad/s: saturated (changed) to 20, and ramped 6 rad/s from rest.
    twist, changed = base_executes(settings, np.zeros(3), [1.0, 0.0, 0.0], TS)
    np.testing.assert_allclose(twist, [0.24, 0.0, 0.0], atol=1e-15)
    assert changed


def drive(navigator, state, now, steps):
    commands = []
    for _ in range(steps):
        command = navigator.step(now, PoseEstimate(now, state, (0, 0, 0, 0), 0.0),
                                 ObstacleReport(now, now, []))
        commands.append(np.array(command.twist))
        state = step_kinematics(state, command.twist, TS)
        now += TS
    return commands, state, now


def test_the_navigator_passes_what_the_base_executes_and_stop_decelerates(settings):
    nav = Navigator(MpcController(settings), navigator_settings(path_layer={'enabled': False}))
    state, now = np.zeros(3), 0.0
    _, state, now = drive(nav, state, now, 1)
    nav.submit_goal(now, (1.5, 0.0, 0.0))
    commands, state, now = drive(nav, state, now, 8)
    # From rest the forward speed grows by one tick's change per step, 0.048 m/s (less 1e-6).
    speeds = [c[0] for c in commands]
    np.testing.assert_allclose(np.diff([0.0] + speeds[:5]), 0.048, rtol=2e-6)
    assert nav.counts['base_limited'] == 0
    np.testing.assert_allclose(nav.applied, commands[-1], atol=1e-12)   # certified: as sent
    moving = nav.applied.copy()
    assert moving[0] > 0.2
    # Operator stop: zero without the barrier; the base decelerates at its limit, and the
    # navigator's applied command follows it (6 rad/s per period: 0.24 m/s at r = 0.04 m).
    nav.set_operator_stop(True)
    commands, state, now = drive(nav, state, now, 1)
    np.testing.assert_array_equal(commands[0], np.zeros(3))
    expected, _ = base_executes(settings, moving, np.zeros(3), TS)
    np.testing.assert_allclose(nav.applied, expected, atol=1e-15)
    assert nav.counts['base_limited'] == 1   # the stop is not certified: the base ramps it
    # Released: the controller continues from what the base executes, within one tick of it.
    nav.set_operator_stop(False)
    before = nav.applied.copy()
    commands, state, now = drive(nav, state, now, 1)
    change = np.abs(settings.wheel_rows() @ (commands[0] - before)).max()
    assert change <= settings.wheel_rate_limit + 1e-12
    assert nav.counts['base_limited'] == 1
