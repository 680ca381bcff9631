"""Safety on the applied step (issue 10): re-centred SCP iterations instead of silent k = 0 slack,
bounded decay rates, the fallback search, the wheel-speed input set and the velocity-uncertainty
growth of the obstacle radius, each against hand-computed geometry."""
import math

import numpy as np
import pytest

from mecanum_nav.barrier import barrier_along
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.model import step_kinematics
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.reference import SetpointReference

INFLATION = 0.235 + 0.03
# mecanum_base config/base.yaml: r = 0.04 m, lx = 0.115 m, ly = 0.135 m, 20 rad/s.
WHEEL_RADIUS, LX, LY, MAX_WHEEL = 0.04, 0.115, 0.135, 20.0


def wheel_speeds(u):
    """Inverse kinematics of mecanum_base.kinematics (FL, FR, RL, RR) [rad/s]."""
    vx, vy, wz = u
    k = LX + LY
    return np.array([vx - vy - k * wz, vx + vy + k * wz, vx + vy - k * wz,
                     vx - vy + k * wz]) / WHEEL_RADIUS


def drive_at_full_speed(controller, x, goal, steps):
    ref = np.tile(goal, (controller.settings.N + 1, 1))
    for _ in range(steps):
        res = controller.step(x, ref, [])
        x = step_kinematics(x, res.u, controller.settings.Ts)
    return x, ref, res


def test_slack_on_applied_step_triggers_a_recentred_iteration():
    # Full-speed plan in +x, obstacle 0.5 m ahead closing at 0.3 m/s: stopping (the only thing one
    # trust-region step from the shifted plan can reach) still needs slack at k = 0; reversing at
    # about -0.2 m/s needs none. Without the wheel-rate rows (a reversal by 0.46 m/s in one
    # step is beyond a 60 rad/s^2 base's 0.048 m/s per step) and without the escape with
    # foresight, whose warm start (backing away) would already be that re-centred plan.
    c = MpcController(ControllerSettings(max_wheel_accel=0.0, escape_lookahead_s=0.0))
    x, ref, res = drive_at_full_speed(c, np.array([-0.5, 0.0, 0.0]), [2.4, 0.0, 0.0], 8)
    assert res.u[0] == pytest.approx(0.26)
    obstacle = ObstacleState(x[0] + 0.5, 0.0, vx=-0.3, radius=0.05, is_static=False)
    res = c.step(x, ref, [obstacle])
    assert res.dcbf_residual[0, 0] >= -c.settings.cbf_tolerance, res.dcbf_residual[0]
    assert res.safety not in ('unsafe',) and res.violation == 0.0 and res.success
    assert res.u[0] < -0.1
    assert res.iterations >= 2
    # The exact D-CBF on the step the robot executes, recomputed from scratch.
    x1 = step_kinematics(x, res.u, 0.1)
    radius = INFLATION + 0.05
    h0 = (x[0] - obstacle.x) ** 2 + x[1] ** 2 - radius ** 2
    h1 = (x1[0] - obstacle.x + 0.03) ** 2 + x1[1] ** 2 - radius ** 2
    assert h1 >= 0.9 * h0 - 1e-4


def test_decay_relaxation_never_goes_deeper_in():
    # Inside the safety circle h < 0: a decay rate w > 1 would relax h(x_{k+1}) >= w (1-g) h(x_k).
    obstacle = ObstacleState(0.25, 0.0, radius=0.05)
    c = MpcController(ControllerSettings(relaxation='decay'))
    x = np.array([0.0, 0.0, 0.0])
    ref = SetpointReference([2.0, 0.0, 0.0])  # goal straight through the obstacle
    h = []
    for i in range(40):
        res = c.step(x, ref.sample(i * 0.1, 0.1, 21), [obstacle])
        h.append(res.h[0, 0])
        if res.decay is not None:
            inside = res.h[:-1, 0] < 0
            assert np.all(res.decay[inside[:res.decay.shape[0]], 0] <= 1.0 + 1e-9)
        x = step_kinematics(x, res.u, 0.1)
    assert h[0] < 0
    assert all(h[k + 1] >= h[k] - 1e-6 for k in range(len(h) - 1) if h[k] < 0), np.round(h, 4)


# -- fallback search ----------------------------------------------------------------------------

def fallback_search(*args):
    from mecanum_nav.controller.mpc import fallback_search as search
    return search(*args)


def predicted_safety_radii(*args):
    from mecanum_nav.barrier import predicted_safety_radii as radii
    return radii(*args)


def _rows(*obstacles):
    return np.array([(o.x, o.y, o.vx, o.vy, o.radius, 1.0, o.velocity_std) for o in obstacles],
                    dtype=float).reshape(-1, 7)


def test_fallback_search_stops_when_standing_still_is_safe():
    s = ControllerSettings().validate()
    u, kind, violation = fallback_search(np.array([1.0, 1.0, 0.0]),
                                         _rows(ObstacleState(1.6, 1.0)), s, 0.1)
    np.testing.assert_array_equal(u, 0.0)
    assert kind == 'stop' and violation == 0.0


def test_fallback_search_avoids_the_arena_edge():
    # Robot 5 mm inside the arena's x_min edge, obstacle 0.5 m away closing from +x at 0.15 m/s:
    # standing still violates the D-CBF at k = 1, the old "straight away" input leaves the arena;
    # moving along the edge (the tangent) satisfies both for the 5 steps checked.
    s = ControllerSettings().validate()
    state = np.array([-0.495, 1.0, 0.0])
    obstacle = ObstacleState(-0.495 + 0.5, 1.0, vx=-0.15, radius=0.05, is_static=False)
    u, kind, violation = fallback_search(state, _rows(obstacle), s, 0.1)
    assert kind == 'escape' and violation == 0.0
    X = [state]
    for k in range(5):
        X.append(step_kinematics(X[-1], u, 0.1))
    X = np.array(X)
    assert np.all(X[:, 0] >= -0.5 - 1e-9)
    h = barrier_along(X, [[obstacle.x, obstacle.y]], [[obstacle.vx, 0.0]], [INFLATION + 0.05], 0.1)
    assert np.all(h[1:, 0] >= 0.9 * h[:-1, 0] - 1e-9)
    assert abs(u[1]) > 0.1  # sideways along the edge


def test_fallback_search_reports_unsafe_and_takes_least_violation():
    # Two obstacles closing from both sides faster than the robot can move: nothing satisfies the
    # barrier; the search says so and takes the least-violating candidate.
    s = ControllerSettings().validate()
    obstacles = [ObstacleState(1.0 + 0.33, 1.0, vx=-0.5, radius=0.05, is_static=False),
                 ObstacleState(1.0 - 0.33, 1.0, vx=0.5, radius=0.05, is_static=False),
                 ObstacleState(1.0, 1.0 + 0.33, vy=-0.5, radius=0.05, is_static=False),
                 ObstacleState(1.0, 1.0 - 0.33, vy=0.5, radius=0.05, is_static=False)]
    u, kind, violation = fallback_search(np.array([1.0, 1.0, 0.0]), _rows(*obstacles), s, 0.1)
    assert kind == 'unsafe' and violation > 0


def test_fallback_through_step_is_labelled():
    # solver_max_iter = 1 makes qpOASES fail: the step falls back. Zero input violates the barrier
    # (obstacle closing), so the result is the search's escape, never a violating 'stop'.
    c = MpcController(ControllerSettings(solver='qpoases', solver_max_iter=1))
    obstacle = ObstacleState(1.45, 1.0, vx=-0.2, radius=0.05, is_static=False)
    res = c.step([1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [obstacle])
    assert not res.success and res.fallback in ('escape', 'unsafe')
    assert res.safety == ('unsafe' if res.fallback == 'unsafe' else 'fallback-stop')
    assert res.dcbf_residual[0, 0] >= -c.settings.cbf_tolerance


# -- input set ------------------------------------------------------------------------------------

@pytest.mark.parametrize('solver', ['qpoases', 'ipopt'])
def test_default_input_set_keeps_wheels_within_limit(solver):
    # Translating diagonally while turning by pi: the paper's box admits (0.26, 0.26, 1.8), whose
    # front-right wheel would need (0.52 + 0.45) / 0.04 = 24 rad/s.
    c = MpcController(ControllerSettings(solver=solver))
    x = np.array([0.0, 0.0, 0.0])
    for _ in range(10):
        res = c.step(x, [2.0, 2.0, math.pi - 0.01], [])
        assert np.max(np.abs(wheel_speeds(res.U.T).T)) <= MAX_WHEEL + 1e-6
        x = step_kinematics(x, res.u, 0.1)


def test_box_input_set_is_the_papers():
    c = MpcController(ControllerSettings(input_set='box', max_wheel_accel=0.0))   # from rest
    res = c.step([0.0, 0.0, 0.0], [2.0, 2.0, math.pi - 0.01], [])
    assert np.max(np.abs(wheel_speeds(res.u))) > MAX_WHEEL


def test_wheel_limits_from_settings():
    s = ControllerSettings().validate()
    assert (s.wheel_radius, s.half_wheelbase, s.half_track, s.max_wheel_speed) == (
        WHEEL_RADIUS, LX, LY, MAX_WHEEL)
    assert s.input_set == 'both'


# -- velocity uncertainty -----------------------------------------------------------------------

def test_predicted_radius_grows_with_velocity_std_by_hand():
    # r_k = r + min(std k Ts, cap): std 0.2 m/s, Ts 0.1 s, cap 0.1 m -> 0, 0.02, 0.04, ..., 0.1.
    radii = predicted_safety_radii([0.3], [0.2], 0.1, 8, 0.1)
    np.testing.assert_allclose(radii[:, 0], [0.3, 0.32, 0.34, 0.36, 0.38, 0.4, 0.4, 0.4])
    X = np.zeros((3, 3))
    h = barrier_along(X, [[1.0, 0.0]], [[0.0, 0.0]], radii[:3], 0.1)
    np.testing.assert_allclose(h[:, 0], [1 - 0.09, 1 - 0.32 ** 2, 1 - 0.34 ** 2])


@pytest.mark.parametrize('solver', ['qpoases', 'ipopt'])
def test_step_uses_grown_radius_on_the_horizon(solver):
    c = MpcController(ControllerSettings(solver=solver))
    obstacle = ObstacleState(1.0, 0.2, radius=0.05, velocity_std=0.1)
    res = c.step([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [obstacle])
    k = np.arange(21)
    radius = INFLATION + 0.05 + np.minimum(0.1 * k * 0.1, 0.1)
    expected = (res.X[:, 0] - 1.0) ** 2 + (res.X[:, 1] - 0.2) ** 2 - radius ** 2
    np.testing.assert_allclose(res.h[:, 0], expected, atol=1e-9)
    r = expected[1:] - 0.9 * expected[:-1]
    assert np.all(r >= -1e-4)
    np.testing.assert_allclose(res.dcbf_residual[:, 0], r, atol=1e-9)
