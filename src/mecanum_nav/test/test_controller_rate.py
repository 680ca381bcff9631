"""Executed = certified (issue 18 part 5): the wheel-speed rate rows of both back-ends and the
time limit of a QP step, with hand-computed expectations.

Numbers used throughout (the shipped robot description and base.yaml): r = 0.04 m,
lx + ly = 0.25 m, max_wheel_accel 60 rad/s^2, base rate 50 Hz: a wheel's speed may change by
60 / 50 = 1.2 rad/s between consecutive inputs, i.e. its rim speed r w by 0.048 m/s. A forward
twist (v, 0, 0) puts v on every rim, so from rest u_0 is at most 0.048 m/s forward."""
import numpy as np
import pytest

from mecanum_base.kinematics import inverse_kinematics, limit_acceleration, saturate
from mecanum_base.robot import robot_description
from mecanum_base.settings import BaseNodeSettings
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import LIMIT_MARGIN, ControllerSettings
from mecanum_nav.model import rollout

RIM_STEP = 0.04 * 60.0 / 50.0   # m/s: r * a_max / rate_hz
SOLVERS = ('qpoases', 'daqp', 'ipopt')


def settings(**changes):
    base = dict(max_wheel_accel=60.0, base_rate_hz=50.0, wheel_radius=0.04,
                half_wheelbase=0.115, half_track=0.135, max_obstacles=2)
    base.update(changes)
    return ControllerSettings(**base).validate()


def goal(s, x, y=0.0, theta=0.0):
    return np.tile([x, y, theta], (s.N + 1, 1))


def rim_changes(s, U, previous):
    """Largest |W (u_k - u_{k-1})| per step k (the rim-speed change of the fastest-changing
    wheel) [m/s]."""
    U = np.asarray(U).reshape(-1, 3)
    deltas = np.diff(np.vstack([np.asarray(previous, dtype=float), U]), axis=0)
    return np.max(np.abs(deltas @ s.wheel_rows().T), axis=1)


def test_defaults_are_the_robot_description_and_base_yaml():
    s = ControllerSettings().validate()
    assert s.max_wheel_accel == robot_description().max_wheel_accel_rad_s2
    assert s.base_rate_hz == BaseNodeSettings.defaults()['rate_hz']
    assert s.uses_wheel_rate_limit == (s.max_wheel_accel > 0.0)
    s = settings()
    assert s.uses_wheel_rate_limit
    assert s.wheel_rate_limit == pytest.approx(
        s.wheel_radius * s.max_wheel_accel / s.base_rate_hz * (1.0 - LIMIT_MARGIN), rel=1e-12)


@pytest.mark.parametrize('field,value', [('max_wheel_accel', -1.0), ('max_wheel_accel', np.inf),
                                         ('base_rate_hz', 0.5), ('qp_time_limit', 0.0),
                                         ('qp_time_limit', -0.1)])
def test_bad_rate_settings_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        settings(**{field: value})


def test_rate_limited_scales_each_change_by_one_factor():
    s = settings()
    # From rest toward (0.2, 0, 0): every wheel's rim change 0.2 > 0.048: scaled to 0.048.
    U = s.rate_limited([[0.2, 0.0, 0.0], [0.2, 0.0, 0.0]], np.zeros(3))
    limit = RIM_STEP * (1.0 - LIMIT_MARGIN)
    np.testing.assert_allclose(U, [[limit, 0.0, 0.0], [2 * limit, 0.0, 0.0]], rtol=1e-12)
    # A rotation: rim change 0.25 * omega per wheel, so omega changes by 0.048 / 0.25 = 0.192.
    U = s.rate_limited([[0.0, 0.0, 1.0]], np.zeros(3))
    np.testing.assert_allclose(U, [[0.0, 0.0, limit / 0.25]], rtol=1e-12)
    # Within the limit: unchanged.
    np.testing.assert_array_equal(s.rate_limited([[0.01, 0.02, 0.0]], np.zeros(3)),
                                  [[0.01, 0.02, 0.0]])
    # Without the limit: unchanged.
    np.testing.assert_array_equal(settings(max_wheel_accel=0.0).rate_limited(
        [[0.2, 0.0, 0.0]], np.zeros(3)), [[0.2, 0.0, 0.0]])


@pytest.mark.parametrize('solver', SOLVERS)
def test_a_step_from_rest_cannot_exceed_a_max_dt_on_any_wheel(solver):
    s = settings(solver=solver)
    result = MpcController(s).step(np.zeros(3), goal(s, 2.0))
    assert result.success, result.status
    # The unconstrained plan would start at full speed (0.26 m/s); one tick allows 0.048 m/s.
    assert result.u[0] == pytest.approx(RIM_STEP, rel=1e-5)
    assert abs(result.u[1]) < 1e-6 and abs(result.u[2]) < 1e-5
    changes = rim_changes(s, result.U, np.zeros(3))
    assert np.all(changes <= RIM_STEP + 1e-12)
    # The whole plan ramps: v_long after k + 1 steps is at most (k + 1) * 0.048 m/s.
    assert np.all(result.U[:, 0] <= RIM_STEP * np.arange(1, s.N + 1) + 1e-9)


@pytest.mark.parametrize('solver', SOLVERS)
def test_without_the_limit_the_same_step_jumps(solver):
    """The plan above is limited by the rate rows, not by anything else: without them u_0 is the
    box bound."""
    s = settings(solver=solver, max_wheel_accel=0.0)
    result = MpcController(s).step(np.zeros(3), goal(s, 2.0))
    assert result.u[0] == pytest.approx(s.v_max, abs=1e-4)


@pytest.mark.parametrize('solver', SOLVERS)
def test_a_moving_robot_cannot_stop_in_one_step(solver):
    """Driving at 0.2 m/s with the goal where it stands: u_0 >= 0.2 - 0.048 = 0.152 m/s (the
    controller brakes as hard as the base allows)."""
    s = settings(solver=solver)
    result = MpcController(s).step(np.zeros(3), goal(s, 0.0),
                                   previous_input=np.array([0.2, 0.0, 0.0]))
    assert result.success, result.status
    assert result.u[0] == pytest.approx(0.2 - RIM_STEP, abs=1e-5)
    assert np.all(rim_changes(s, result.U, [0.2, 0.0, 0.0]) <= RIM_STEP + 1e-12)


def test_both_back_ends_agree_on_the_rate_limited_plan():
    """Driving at (0.1, 0.05, 0) toward a goal 1.2 m away: every back-end speeds up by exactly one
    tick's change on the fastest wheel (FR and RL carry v_long + v_lat: 0.15 -> 0.198 m/s, so
    u_0 = (0.148, 0.05, 0)); the SCP-QP (both solvers) and IPOPT reach the same applied input
    and cost (the later plan is flat in the cost: compared through the cost)."""
    results = {}
    previous = np.array([0.1, 0.05, 0.0])
    for solver in SOLVERS:
        s = settings(solver=solver, max_iterations=8, qp_time_limit=None)
        controller = MpcController(s)
        for _ in range(3):   # the SCP converges over the steps (same state: a fixed point)
            result = controller.step(np.zeros(3), goal(s, 1.0, 0.6), previous_input=previous)
        assert result.success, (solver, result.status)
        assert np.all(rim_changes(s, result.U, previous) <= RIM_STEP + 1e-12), solver
        results[solver] = result
    for solver, result in results.items():
        np.testing.assert_allclose(result.u, [0.1 + RIM_STEP, 0.05, 0.0], atol=1e-6,
                                   err_msg=solver)
        assert result.cost == pytest.approx(results['ipopt'].cost, rel=1e-5), solver
    np.testing.assert_allclose(results['daqp'].U, results['qpoases'].U, atol=1e-6)


@pytest.mark.parametrize('solver', SOLVERS)
def test_a_previous_input_outside_the_input_set_still_solves(solver):
    """The base executing something the controller could not command (2 m/s: above the box and
    the wheel polytope): the previous input is fitted into the input set, the guess rate-limited
    from it, and the step solves; its change from the fitted previous input is within a tick."""
    s = settings(solver=solver)
    result = MpcController(s).step(np.zeros(3), goal(s, 0.0),
                                   previous_input=np.array([2.0, 0.0, 0.0]))
    assert result.success, result.status
    fitted = s.fit_input(np.array([2.0, 0.0, 0.0]))
    np.testing.assert_allclose(fitted, [s.v_max, 0.0, 0.0])
    assert rim_changes(s, result.U[:1], fitted)[0] <= RIM_STEP + 1e-12


def test_the_base_executes_a_certified_plan_unchanged():
    """The commands of a closed loop on the model, fed to base_node's own functions tick by tick
    (5 ticks of 20 ms per 0.1 s input): never saturated, never acceleration-limited."""
    s = settings()
    controller = MpcController(s)
    geometry = robot_description().geometry()
    published, state, previous = np.zeros(4), np.zeros(3), np.zeros(3)
    for _ in range(30):
        result = controller.step(state, goal(s, 1.0, 0.5, 0.8), previous_input=previous)
        target, factor = saturate(inverse_kinematics(geometry, *result.u), 20.0)
        assert factor == 1.0
        for _ in range(5):
            published, limited = limit_acceleration(published, target, 60.0, 0.02)
            assert not limited
        np.testing.assert_array_equal(published, target)
        state = rollout(state, result.u[None, :], s.Ts)[1]
        previous = result.u


def test_an_overrun_applies_the_shifted_plan_and_is_counted():
    s = settings(qp_time_limit=1e-9)
    controller = MpcController(s)
    first = controller.step(np.zeros(3), goal(s, 1.0))
    # A cold solve has no previous plan to fall back to: not limited.
    assert first.success and not first.overrun
    second = controller.step(np.zeros(3), goal(s, 1.0), previous_input=first.u)
    assert second.overrun and not second.success
    assert second.fallback == 'shifted-plan' and second.safety == 'fallback-plan'
    assert 'time limit' in second.status
    np.testing.assert_array_equal(second.u, first.U[1])   # the previous plan, one step on
    # The shifted plan respects the rate limit from the command it follows.
    assert rim_changes(s, second.u[None, :], first.u)[0] <= RIM_STEP + 1e-12
    # A generous limit: no overrun.
    relaxed = MpcController(settings(qp_time_limit=5.0))
    relaxed.step(np.zeros(3), goal(s, 1.0))
    assert not relaxed.step(np.zeros(3), goal(s, 1.0)).overrun


def test_the_search_picks_what_the_base_executes_unchanged():
    # A robot driving forward at 0.2 m/s with a fast obstacle head-on: the least-violation
    # search's candidates (e.g. full speed backwards) are rate limited from the command the base
    # executes, so its pick changes no rim speed by more than one tick's 0.048 m/s (less the
    # margin) and the base passes it whole; the kind is the unlimited candidate's.
    from mecanum_nav.controller.mpc import least_violation_search, rate_feasible
    from mecanum_nav.obstacles import ObstacleState
    s = settings()
    state, previous = np.array([1.0, 1.0, 0.0]), np.array([0.2, 0.0, 0.0])
    ob = ObstacleState(1.7, 1.0, vx=-1.0, radius=0.1, is_static=False)
    rows = np.array([[ob.x, ob.y, ob.vx, ob.vy, ob.radius, 1.0, 0.0]])
    free = least_violation_search(state, rows, s, s.gamma)
    limited = least_violation_search(state, rows, s, s.gamma, previous=previous)
    assert rim_changes(s, free.u, previous)[0] > RIM_STEP       # the unlimited pick jumps
    assert rim_changes(s, limited.u, previous)[0] <= RIM_STEP * (1.0 - LIMIT_MARGIN) + 1e-12
    assert limited.kind in ('escape', 'unsafe')
    # rate_feasible by hand: from (0.2, 0, 0) toward (-0.26, 0, 0) every rim changes by 0.46;
    # scaled to (0.048 (1 - margin)) / 0.46 of the way
    u = rate_feasible(np.array([[-0.26, 0.0, 0.0]]), previous, s)[0]
    step = RIM_STEP * (1.0 - LIMIT_MARGIN)
    np.testing.assert_allclose(u, [0.2 - step, 0.0, 0.0], atol=1e-12)
    assert rate_feasible(np.array([[0.21, 0.0, 0.0]]), previous, s)[0][0] == pytest.approx(0.21)
