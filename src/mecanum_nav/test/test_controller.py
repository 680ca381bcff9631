"""MPC-DCBF controller: closed loops with the exact model, the D-CBF inequality on every returned
plan, baselines, edge cases (start inside / goal inside / overlapping obstacles), angle wrapping."""
import math

import numpy as np
import pytest

from mecanum_nav.barrier import barrier_along, dcbf_residual
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.model import step_kinematics
from mecanum_nav.reference import PathReference, SetpointReference

TS = 0.1
INFLATION = 0.235 + 0.03


def closed_loop(controller, start, reference, obstacles_at, steps, check=None):
    """Run the controller on the exact kinematics; obstacles_at(t) gives the obstacle list."""
    s = controller.settings
    x = np.asarray(start, dtype=float)
    states, results = [x.copy()], []
    for i in range(steps):
        t = i * s.Ts
        obstacles = obstacles_at(t)
        res = controller.step(x, reference.sample(t, s.Ts, s.N + 1), obstacles)
        if check is not None:
            check(res, x, obstacles)
        results.append(res)
        x = step_kinematics(x, res.u, s.Ts)
        states.append(x.copy())
    return np.array(states), results


def clearance(states, obstacle):
    """Minimum distance between robot centre and obstacle centre minus the safety radius."""
    d = np.linalg.norm(states[:, :2] - [obstacle.x, obstacle.y], axis=1)
    return float(np.min(d - (INFLATION + obstacle.radius)))


def assert_plan_satisfies_dcbf(res, x, obstacles, gamma, horizon=None, tol=1e-4):
    """Recompute h along the returned plan from scratch and check eq. 15 up to the slack."""
    s_pos = np.array([[o.x, o.y] for o in obstacles]).reshape(-1, 2)
    s_vel = np.array([[o.vx, o.vy] for o in obstacles]).reshape(-1, 2)
    radii = INFLATION + np.array([o.radius for o in obstacles])
    np.testing.assert_allclose(res.X[0, :2], x[:2], atol=1e-12)
    h = barrier_along(res.X, s_pos, s_vel, radii, TS)
    np.testing.assert_allclose(h, res.h, atol=1e-12)
    r = dcbf_residual(h, gamma, horizon=horizon)
    assert np.all(r + res.slack[None, :] >= -tol), (r.min(), res.slack)


@pytest.mark.parametrize('solver', ['daqp', 'qpoases', 'ipopt'])
def test_free_setpoint_reaches_goal(solver):
    c = MpcController(ControllerSettings(solver=solver))
    states, results = closed_loop(c, [0, 0, 0], SetpointReference([2.0, 2.0, 0.0]),
                                  lambda t: [], 130 if solver != 'ipopt' else 120)
    assert np.linalg.norm(states[-1, :2] - [2.0, 2.0]) <= 0.02
    assert abs(states[-1, 2]) <= math.radians(2)
    assert all(r.success and r.fallback is None for r in results)
    assert all(np.all(np.abs(r.U[:, :2]) <= 0.26 + 1e-9) and np.all(np.abs(r.U[:, 2]) <= 1.8 + 1e-9)
               for r in results)
    assert results[0].min_barrier == math.inf and results[0].h.shape == (21, 0)


def test_heading_pi_from_minus_pi_does_not_spin():
    c = MpcController(ControllerSettings())
    start = [1.0, 1.0, -math.pi + 0.01]
    states, results = closed_loop(c, start, SetpointReference([1.0, 1.0, math.pi]), lambda t: [], 10)
    turned = np.sum([r.u[2] for r in results]) * TS
    assert abs(turned + 0.01) < 2e-3  # turned the short way, -0.01 rad
    assert max(abs(r.u[2]) for r in results) <= 0.11


@pytest.mark.parametrize('solver', ['daqp', 'ipopt'])
def test_static_obstacle_dcbf_holds_on_every_plan(solver):
    obstacle = ObstacleState(1.0, 0.5, radius=0.05)
    c = MpcController(ControllerSettings(solver=solver))

    def check(res, x, obstacles):
        assert res.success, res.status
        assert_plan_satisfies_dcbf(res, x, obstacles, 0.1)
        assert res.max_slack == 0.0  # feasible without relaxation

    states, results = closed_loop(c, [0, 0, 0], SetpointReference([2.0, 1.0, 0.0]),
                                  lambda t: [obstacle], 110 if solver == 'daqp' else 90, check)
    assert clearance(states, obstacle) >= -1e-6
    if solver == 'daqp':
        assert np.linalg.norm(states[-1, :2] - [2.0, 1.0]) <= 0.02
    assert any(r.num_active > 0 for r in results)


def test_moving_obstacles_dcbf_holds_and_no_collision():
    def obstacles_at(t):
        return [ObstacleState(1.8 - 0.15 * t, 0.9, vx=-0.15, radius=0.05, id=11, is_static=False),
                ObstacleState(0.6, 1.6 - 0.1 * t, vy=-0.1, radius=0.05, id=12, is_static=False)]

    c = MpcController(ControllerSettings())
    dmin = [math.inf]

    def check(res, x, obstacles):
        assert res.success, res.status
        assert_plan_satisfies_dcbf(res, x, obstacles, 0.1)
        for o in obstacles:
            dmin[0] = min(dmin[0], np.hypot(x[0] - o.x, x[1] - o.y) - INFLATION - o.radius)

    closed_loop(c, [0, 0, 0], SetpointReference([2.0, 2.0, 0.0]), obstacles_at, 120, check)
    assert dmin[0] >= -1e-6


def test_unconstrained_mpc_gets_closer_than_dcbf():
    # With |v_long|, |v_lat| <= v_max the unconstrained path runs diagonally first: obstacle on it.
    obstacle = ObstacleState(0.6, 0.6, radius=0.05)
    ref = SetpointReference([2.0, 1.0, 0.0])
    clear = {}
    for variant in ('mpc-dcbf', 'mpc-dc', 'mpc'):
        c = MpcController(ControllerSettings(controller=variant))
        states, results = closed_loop(c, [0, 0, 0], ref, lambda t: [obstacle], 80)
        clear[variant] = clearance(states, obstacle)
        if variant == 'mpc':
            assert not any(r.active.any() for r in results)
            assert np.all(np.isinf(results[0].dcbf_residual))
    assert clear['mpc'] < clear['mpc-dcbf'] - 0.05
    assert clear['mpc'] < 0.0 <= clear['mpc-dcbf'] + 1e-6
    assert clear['mpc-dc'] >= -1e-6


def test_mpc_dc_keeps_distance_constraint_on_plan():
    obstacle = ObstacleState(1.0, 0.5, radius=0.05)
    c = MpcController(ControllerSettings(controller='mpc-dc'))

    def check(res, x, obstacles):
        assert np.all(res.h[1:] + res.max_slack >= -1e-4)

    closed_loop(c, [0, 0, 0], SetpointReference([2.0, 1.0, 0.0]), lambda t: [obstacle], 60, check)


@pytest.mark.parametrize('max_wheel_accel', [0.0, 60.0])
def test_start_inside_safety_circle_moves_out(max_wheel_accel):
    obstacle = ObstacleState(0.25, 0.0, radius=0.05)  # centre 0.25 m away, safety radius 0.315
    c = MpcController(ControllerSettings(max_wheel_accel=max_wheel_accel))
    states, results = closed_loop(c, [0, 0, 0], SetpointReference([2.0, 2.0, 0.0]),
                                  lambda t: [obstacle], 60)
    h = [r.h[0, 0] for r in results]
    assert h[0] < 0
    assert all(r.success for r in results)
    if max_wheel_accel == 0.0:
        # With instant velocity changes h grows by gamma |h| per step from the first step on;
        # from rest under the wheel-rate limit (0.048 m/s more per step) the first steps cannot,
        # they need slack, and the robot still leaves the circle.
        assert all(h[k + 1] >= 0.9 * h[k] - 1e-6 for k in range(len(h) - 1) if h[k] < 0)
    assert h[-1] >= 0 and np.linalg.norm(states[-1, :2] - states[0, :2]) > 0.3


def test_start_at_obstacle_centre_still_moves():
    obstacle = ObstacleState(0.0, 0.0, radius=0.05)  # no barrier gradient at the centre
    c = MpcController(ControllerSettings())
    states, results = closed_loop(c, [0, 0, 0], SetpointReference([2.0, 2.0, 0.0]),
                                  lambda t: [obstacle], 40)
    assert results[0].max_slack > 0 and results[0].active[0]
    assert np.linalg.norm(states[-1, :2]) > 0.3


def test_goal_inside_obstacle_stops_at_boundary():
    obstacle = ObstacleState(2.0, 1.0, radius=0.1)
    c = MpcController(ControllerSettings())
    states, results = closed_loop(c, [0.5, 1.0, 0], SetpointReference([2.0, 1.0, 0.0]),
                                  lambda t: [obstacle], 150)
    dist = np.linalg.norm(states[-1, :2] - [2.0, 1.0]) - INFLATION - 0.1
    assert -1e-6 <= dist <= 0.01  # parked on the safety circle
    assert np.linalg.norm(results[-1].u) < 1e-3 and results[-1].success
    assert results[-1].active[0]


def test_overlapping_obstacles_never_entered():
    # Two circles overlapping across the straight line from start to goal: the union is avoided.
    obstacles = [ObstacleState(1.0, 0.45, radius=0.1), ObstacleState(1.05, 0.6, radius=0.1)]
    c = MpcController(ControllerSettings())
    states, results = closed_loop(c, [0, 0.4, 0], SetpointReference([2.0, 0.7, 0.0]),
                                  lambda t: obstacles, 150)
    assert min(clearance(states, o) for o in obstacles) >= -1e-6
    assert all(r.success for r in results)
    assert np.linalg.norm(states[-1, :2] - [2.0, 0.7]) <= 0.02


def test_decay_relaxation_holds_with_rates():
    obstacle = ObstacleState(1.0, 0.5, radius=0.05)
    c = MpcController(ControllerSettings(relaxation='decay'))

    def check(res, x, obstacles):
        assert res.success, res.status
        assert res.decay.shape == (20, 1) and np.all(res.decay >= 0)
        h = res.h
        r = h[1:] - res.decay * 0.9 * h[:-1]
        assert np.all(r + res.slack >= -1e-4)
        np.testing.assert_allclose(r, res.dcbf_residual, atol=1e-12)

    states, _ = closed_loop(c, [0, 0, 0], SetpointReference([2.0, 1.0, 0.0]),
                            lambda t: [obstacle], 110, check)
    assert clearance(states, obstacle) >= -1e-6
    assert np.linalg.norm(states[-1, :2] - [2.0, 1.0]) <= 0.02


def test_trajectory_tracking_square():
    ref = PathReference.square([0.0, 0.0], side=1.0, speed=0.15, heading='fixed')
    c = MpcController(ControllerSettings())
    states, results = closed_loop(c, [0, 0, 0], ref, lambda t: [], 200)
    poses = np.array([ref.pose_at(i * TS) for i in range(201)])
    err = np.linalg.norm(states[:, :2] - poses[:, :2], axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 0.03
    assert all(r.success for r in results)


def test_qp_and_ipopt_agree_on_one_step():
    obstacle = ObstacleState(0.7, 0.3, radius=0.05)
    x_ref = np.tile([2.0, 1.0, 0.0], (21, 1))
    results = {}
    for solver in ('daqp', 'ipopt'):
        c = MpcController(ControllerSettings(solver=solver, max_iterations=30,
                                             scp_step_tolerance=1e-6, max_wheel_accel=0.0))
        # (without the wheel-rate rows: their agreement is test_controller_rate.py's)
        results[solver] = c.step([0.0, 0.0, 0.0], x_ref, [obstacle])
    qp, nlp = results['daqp'], results['ipopt']
    assert qp.success and nlp.success
    assert qp.cost == pytest.approx(nlp.cost, rel=1e-3)
    np.testing.assert_allclose(qp.U[:5], nlp.U[:5], atol=5e-3)


def test_more_obstacles_than_slots_constrains_nearest():
    obstacles = [ObstacleState(5.0 + i, 5.0, radius=0.05) for i in range(3)]
    obstacles.append(ObstacleState(0.7, 0.0, radius=0.05))
    c = MpcController(ControllerSettings(max_obstacles=2))
    res = c.step([0, 0, 0], np.tile([2.0, 0.0, 0.0], (21, 1)), obstacles)
    assert res.h.shape == (21, 4) and res.slack.shape == (4,) and res.active.shape == (4,)
    assert np.all(np.isinf(res.dcbf_residual[:, 1:3]))  # the two farthest get no slot
    assert np.all(np.isfinite(res.dcbf_residual[:, [0, 3]]))
    assert np.all(dcbf_residual(res.h[:, 3:], 0.1) >= -1e-4)


def test_live_update_without_rebuild_and_structural_rebuild():
    c = MpcController(ControllerSettings())
    backend = c._backend
    assert c.update_settings(gamma=0.3, d_safe=0.05, v_max=0.2, omega_max=1.0, Q=[10, 10, 1],
                             R=[1, 1, 1], controller='mpc-dc') is False
    assert c._backend is backend and c.settings.gamma == 0.3
    res = c.step([0, 0, 0], np.tile([2.0, 0.0, 0.0], (21, 1)), [])
    assert np.max(np.abs(res.U[:, :2])) <= 0.2 + 1e-9 and np.max(np.abs(res.U[:, 2])) <= 1.0 + 1e-9
    assert c.update_settings(N=10) is True and c._backend is not backend
    res = c.step([0, 0, 0], np.tile([2.0, 0.0, 0.0], (11, 1)), [])
    assert res.X.shape == (11, 3) and res.U.shape == (10, 3)


def test_cbf_horizon_shorter_than_prediction():
    c = MpcController(ControllerSettings(cbf_horizon=5))
    res = c.step([0, 0, 0], np.tile([2.0, 0.0, 0.0], (21, 1)), [ObstacleState(0.8, 0.0)])
    assert res.dcbf_residual.shape == (5, 1)
    assert np.all(dcbf_residual(res.h, 0.1, horizon=5) >= -1e-4)


def test_shipped_yaml_equals_defaults():
    import os
    import yaml
    path = os.path.join(os.path.dirname(__file__), '..', 'config', 'controller.yaml')
    with open(path) as f:
        shipped = ControllerSettings.from_dict(yaml.safe_load(f))
    # the one difference: the real-time guard of the deployed node (offline runs have none)
    assert ControllerSettings().qp_time_limit is None and shipped.qp_time_limit == 0.05
    assert shipped == ControllerSettings(qp_time_limit=0.05).validate()
