"""Settings and input validation (ValueError naming the field) and the solver failure path."""
import math

import numpy as np
import pytest

from mecanum_nav.barrier import barrier
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.controller.solvers import available_solvers
from mecanum_nav.obstacles import ObstacleState

REF = np.tile([2.0, 1.0, 0.0], (21, 1))


@pytest.mark.parametrize('field, value', [
    ('Ts', 0.0), ('Ts', float('nan')), ('Ts', -0.1), ('N', 0), ('N', 2.5), ('cbf_horizon', 0),
    ('cbf_horizon', 21), ('gamma', 1.5), ('gamma', -0.1), ('d_safe', -0.01),
    ('robot_radius', float('inf')), ('v_max', 0.0), ('omega_max', -1.0),
    ('Q', [1.0, 2.0]), ('Q', [1.0, -2.0, 3.0]), ('Q', [1.0, float('nan'), 3.0]),
    ('R', [0.2, 0.0, 0.1]), ('Q_terminal', [1, 2, -3]), ('slack_weight', 0.0),
    ('slack_linear_weight', -1.0), ('arena_slack_weight', 0.0), ('P_w', 0.0),
    ('relaxation', 'soft'), ('arena', [2.5, -0.5, -0.5, 2.5]), ('arena', [0, 1, 0]),
    ('max_obstacles', -1), ('controller', 'pid'), ('solver', 'nonexistent'),
    ('max_iterations', 0), ('scp_step_tolerance', 0.0), ('scp_proximal_weight', -1.0),
    ('scp_trust_region_omega', 0.0), ('cbf_tolerance', 0.0), ('solver_max_iter', 0),
    ('solver_time_limit', -1.0), ('v_max', True), ('gamma', 'a lot')])
def test_bad_setting_rejected_naming_field(field, value):
    with pytest.raises(ValueError, match=field):
        ControllerSettings(**{field: value}).validate()
    with pytest.raises(ValueError, match=field):
        MpcController(ControllerSettings(**{field: value}))


def test_from_dict_unknown_key_and_round_trip():
    with pytest.raises(ValueError, match='gamm'):
        ControllerSettings.from_dict({'gamm': 0.2})
    s = ControllerSettings.from_dict({'gamma': 0.2, 'Q': [1, 2, 3]})
    assert s.gamma == 0.2 and s.Q == (1.0, 2.0, 3.0)
    assert ControllerSettings.from_dict(s.to_dict()) == s
    assert s.replace(N=10).N == 10
    with pytest.raises(ValueError, match='N'):
        s.replace(N=-1)
    with pytest.raises(ValueError, match='unknown'):
        s.replace(horizon=3)


def test_available_solvers_production_first():
    names = available_solvers()
    assert names[0] == ControllerSettings().solver and 'ipopt' in names


def test_update_settings_validates():
    c = MpcController(ControllerSettings())
    with pytest.raises(ValueError, match='gamma'):
        c.update_settings(gamma=2.0)
    assert c.settings.gamma == 0.1


@pytest.fixture(scope='module')
def controller():
    return MpcController(ControllerSettings())


@pytest.mark.parametrize('state, match', [
    ([0.0, 0.0], 'state'), ([0.0, float('nan'), 0.0], 'state'), ([[0, 0, 0]], 'state'),
    (5.0, 'state'), ([0.0, 0.0, float('inf')], 'state')])
def test_bad_state(controller, state, match):
    with pytest.raises(ValueError, match=match):
        controller.step(state, REF, [])


@pytest.mark.parametrize('x_ref', [np.zeros((20, 3)), np.zeros((21, 2)),
                                   np.full((21, 3), np.nan), [1.0, 2.0]])
def test_bad_reference(controller, x_ref):
    with pytest.raises(ValueError, match='x_ref'):
        controller.step([0, 0, 0], x_ref, [])


def test_single_pose_reference_is_broadcast(controller):
    res = controller.step([0, 0, 0], [2.0, 1.0, 0.0], [])
    assert res.success and res.X.shape == (21, 3)


@pytest.mark.parametrize('field, value', [
    ('x', float('nan')), ('y', float('inf')), ('vx', float('nan')), ('vy', None),
    ('radius', -0.1), ('radius', 'big'), ('x', True), ('radius', np.array([0.1, 0.2]))])
def test_bad_obstacle_names_index_and_field(controller, field, value):
    good = ObstacleState(1.0, 1.0)
    bad = ObstacleState(1.0, 1.0)
    setattr(bad, field, value)
    with pytest.raises(ValueError, match=r'obstacles\[1\]\.%s' % field):
        controller.step([0, 0, 0], REF, [good, bad])


@pytest.mark.parametrize('solver', ['daqp', 'qpoases', 'ipopt'])
def test_solver_failure_uses_shifted_plan_then_stop(solver):
    obstacle = ObstacleState(0.6, 0.3, radius=0.05)
    c = MpcController(ControllerSettings(solver=solver))
    first = c.step([0, 0, 0], REF, [obstacle])
    assert first.success and first.fallback is None
    c.update_settings(solver_max_iter=1)  # forces the solver to give up on this problem
    res = c.step(first.X[1], REF, [obstacle])
    assert not res.success and res.fallback == 'shifted-plan'
    assert 'fallback shifted-plan' in res.status
    np.testing.assert_allclose(res.U[:-1], first.U[1:], atol=1e-12)
    np.testing.assert_allclose(res.U[-1], 0.0)
    assert np.all(res.dcbf_residual >= -1e-4)
    # A fresh controller has no plan to shift: it stops, which is safe here.
    fresh = MpcController(ControllerSettings(solver=solver, solver_max_iter=1))
    res = fresh.step([0, 0, 0], REF, [obstacle])
    assert not res.success and res.fallback == 'stop'
    np.testing.assert_allclose(res.u, 0.0)


def test_failure_stop_respects_barrier_when_obstacle_closes_in():
    # Obstacle moving at the robot: standing still would violate h(x1) >= (1 - gamma) h(x0), so the
    # fallback search escapes instead (labelled 'escape', not 'stop').
    obstacle = ObstacleState(0.40, 0.0, vx=-0.3, radius=0.05, is_static=False)
    c = MpcController(ControllerSettings(solver='ipopt', solver_max_iter=1))
    res = c.step([0, 0, 0], REF, [obstacle])
    assert not res.success and res.fallback == 'escape' and res.safety == 'fallback-stop'
    h0 = barrier([0, 0], [0.40, 0.0], 0.235 + 0.03 + 0.05)
    h1 = barrier(res.X[1], [0.40 - 0.03, 0.0], 0.235 + 0.03 + 0.05)
    assert h1 >= 0.9 * h0 - 1e-9
    assert res.u[0] < 0


def test_shifted_plan_rejected_when_it_would_hit_a_new_obstacle():
    # Without the wheel-rate rows: the first plan at full speed puts X[5] 0.13 m ahead.
    c = MpcController(ControllerSettings(solver='ipopt', max_wheel_accel=0.0))
    first = c.step([0, 0, 0], REF, [])
    c.update_settings(solver_max_iter=1)
    blocker = ObstacleState(*first.X[5, :2], radius=0.05)
    res = c.step(first.X[1], REF, [blocker])
    # The robot is inside the blocker's safety circle: standing still violates the D-CBF there.
    assert res.fallback == 'escape' and not res.success
    assert res.dcbf_residual[0, 0] >= -1e-4
    assert math.isfinite(res.min_barrier)
